//! Hardware abstraction for RGF.
//!
//! # Shape
//!
//! * [`traits`]: the [`Lifecycle`] (configure → activate → cyclic read/write → deactivate →
//!   shutdown, ros2_control style), [`Base`] (body twist in, odometry out), [`Arm`] (six joint
//!   velocities in, joint positions/velocities out), [`Gripper`] (stroke fraction and effort
//!   in, position and "holding an object" out) and [`Robot`] (the 9-DoF composite the
//!   controller uses, joint order `base_x, base_y, base_yaw, joint_1..joint_6`).
//! * [`error`]: every driver has its own error type; all map to the shared, non-exhaustive
//!   [`ErrorKind`].
//! * [`time`]: time is an explicit input. Cyclic calls take `now: Time`; lifecycle transitions
//!   that must wait (configuring the Pumas, decelerating) take a `&mut dyn Clock`, which is a
//!   [`WallClock`] on the robot and a [`SimClock`] in tests (simulated time runs as fast as the
//!   CPU allows).
//! * [`puma`]: the Puma CAN frame codec (pure), the [`can::CanTransport`] trait with a
//!   SocketCAN and an in-memory implementation, and simulated Puma devices.
//! * [`dingo`]: the Dingo-O base over CAN (mecanum kinematics, odometry, watchdog, limits).
//! * [`cmd_vel`]: the base over Clearpath's ROS 2 `cmd_vel` (lock-free hand-over to the
//!   controller's non-RT ROS 2 thread, which publishes and subscribes).
//! * [`kinova`]: the Gen3 Lite through ros2_kortex's `joint_trajectory_controller`
//!   (lock-free hand-over; trajectory generation from the velocity command).
//! * [`gripper`]: the Gen3 Lite's gripper through ros2_kortex's `GripperCommand` action
//!   (lock-free hand-over; goal → state, held detection, timeouts, faults).
//! * [`mock`]: a simulated Dingo + Gen3 Lite built from the real drivers over simulated
//!   devices, with lag, acceleration limits, noise, latency and fault injection.
//! * [`config`]: the `hal.toml` schema (`deploy/dinova/hal.toml`).
//!
//! # Real-time rules
//!
//! Cyclic `read`/`write` never allocate, never block and never panic: all buffers are
//! fixed-size (`heapless`), frames that do not decode are counted and dropped, and every
//! failure is returned as an error value.

// Index loops over fixed-size joint/wheel arrays read clearer than zipped iterators; enum
// variants are kept unboxed on purpose (no allocation on the RT path).
#![allow(clippy::needless_range_loop, clippy::large_enum_variant)]

pub mod alloc_count;
pub mod can;
pub mod cmd_vel;
pub mod config;
pub mod dingo;
pub mod error;
pub mod fuzzing;
pub mod gripper;
pub mod kinova;
pub mod mecanum;
pub mod mock;
pub mod puma;
pub mod ramp;
pub mod spsc;
pub mod time;
pub mod traits;

pub use error::{Error, ErrorKind};
pub use time::{Clock, SimClock, Time, WallClock};
pub use traits::{
    world_to_body, Arm, ArmCommand, ArmState, Base, BaseArm, BaseState, BodyTwist, ErrorType,
    Gripper, GripperCommand, GripperState, Lifecycle, LifecycleState, Robot, RobotError,
    RobotState, ARM_DOF, ROBOT_DOF,
};
