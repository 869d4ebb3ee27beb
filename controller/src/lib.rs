//! RGF controller: the robot model and kinematics shared with the planner, the
//! geometric-fabrics whole-body controller, and its real-time loop.
//!
//! Shape (after Pinocchio): an immutable [`model::Model`] built once from URDF + config,
//! and a mutable preallocated [`kinematics::Data`] workspace that every cyclic call fills
//! without allocating.

pub mod app;
pub mod config;
pub mod fabrics;
pub mod fault_marker;
pub mod fuzzing;
pub mod kinematics;
pub mod logging;
pub mod model;
pub mod progress;
pub mod proxies;
pub mod quat;
#[cfg(feature = "ros2")]
pub mod ros;
pub mod rt;
pub mod safety;
pub mod sd_notify;
pub mod supervisor;

/// The Dingo-O + Kinova Gen3 Lite has 9 DoF: base_x, base_y, base_yaw, joint_1..joint_6.
pub const DINOVA_DOF: usize = 9;
