//! The ROS 2 link (feature `ros2`): message types ([`msgs`], standard messages and
//! `rgf_msgs`), validation and time conversion ([`convert`]), node and QoS helpers
//! ([`node`]) and the controller's bridge thread ([`bridge`]).
//!
//! Topics of robot `<ns>` (all under `/<ns>/`):
//!
//! | topic | type | QoS | controller |
//! |---|---|---|---|
//! | `subgoal` | `rgf_msgs/Subgoal` | reliable, keep-last 10, volatile | in |
//! | `obstacles` | `rgf_msgs/ObstacleArray` | best effort (matches any publisher), keep-last 1 | in |
//! | `/<peer>/collision_spheres` | `rgf_msgs/CollisionSpheres` | best effort, keep-last 1 | in |
//! | `joint_states` | `sensor_msgs/JointState` | best effort, keep-last 1 | out |
//! | `ee_pose` | `geometry_msgs/PoseStamped` | best effort, keep-last 1 | out |
//! | `collision_spheres` | `rgf_msgs/CollisionSpheres` | best effort, keep-last 1 | out |
//! | `diagnostics` | `diagnostic_msgs/DiagnosticArray` | reliable, keep-last 10 | out |
//!
//! With `--hal dingo-kinova` the same thread also serves the drivers ([`hw`]; topic names
//! from `hal.toml`): the arm's `sensor_msgs/JointState` in (best effort) and
//! `trajectory_msgs/JointTrajectory` or `std_msgs/Float64MultiArray` out (reliable), and
//! with `base.driver = "cmd_vel"` `geometry_msgs/Twist` out (reliable) and
//! `nav_msgs/Odometry` in (best effort). The gripper's `control_msgs/action/GripperCommand`
//! client is [`gripper`] (hal.toml `[gripper]`; not yet served by the bridge thread).
//!
//! Always, the operator's safety inputs ([`operator`], names from `hal.toml` `[operator]`):
//! the e-stop `std_msgs/Bool` in (latched or best effort), an optional heartbeat
//! (`std_msgs/Header`) in, ros2_kortex's fault state `example_interfaces/Bool` in, and the
//! `std_srvs/srv/Trigger` services `pause`, `resume` and `reset_fault` (the last forwarded
//! to ros2_kortex's `example_interfaces/srv/Trigger` `reset_fault`).

pub mod bridge;
pub mod convert;
pub mod gripper;
pub mod hw;
pub mod msgs;
pub mod node;
pub mod operator;

/// The mio (1.x) that ros2-client's subscriptions register with.
pub use mio;

/// Topic names (relative to the robot's namespace).
pub mod topics {
    /// Planner → controller subgoals.
    pub const SUBGOAL: &str = "subgoal";
    /// Perception → planner, controller obstacles.
    pub const OBSTACLES: &str = "obstacles";
    /// Robot state.
    pub const JOINT_STATES: &str = "joint_states";
    /// Tool pose.
    pub const EE_POSE: &str = "ee_pose";
    /// This robot's collision spheres, for the others.
    pub const COLLISION_SPHERES: &str = "collision_spheres";
    /// Health.
    pub const DIAGNOSTICS: &str = "diagnostics";
    /// Perception → planner grasp candidate.
    pub const GRASP_CANDIDATE: &str = "grasp_candidate";
    /// `rgf_msgs/GraspCandidate` (pose, approach interval and axes): perception → planner.
    pub const GRASP: &str = "grasp";
    /// Planner → RViz etc.: the subgoal pose.
    pub const EE_SUBGOAL: &str = "ee_subgoal";
    /// Planner waypoints.
    pub const PLANNED_TRAJECTORY: &str = "planned_trajectory";
    /// Planner markers.
    pub const MARKERS: &str = "planner_markers";
}
