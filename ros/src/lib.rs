//! RGF's ROS 2 link, shared by the controller and the planner (on ros2-client over RustDDS,
//! wire-compatible with ROS 2 Jazzy, or Humble with the `humble` feature):
//!
//! - [`msgs`]: message types, one module per ROS 2 package (standard messages and this
//!   project's `rgf_msgs`, `deploy/ros/rgf_msgs`), their CDR bytes and `.msg` definitions;
//! - [`node`]: a node with its QoS profiles, publishers and non-blocking subscriptions;
//! - [`hw`] and [`gripper`]: the ROS 2 halves of the HAL's drivers (ros2_kortex's arm
//!   topics, a `cmd_vel` base, the Gen3 Lite gripper's `GripperCommand` action), which the
//!   drivers in `rgf_hal` reach through lock-free queues;
//! - [`topics`]: the topic names under a robot's namespace.
//!
//! The controller's bridge thread and the conversions to its own types are in
//! `rgf_controller::ros`.

pub mod gripper;
pub mod hw;
pub mod msgs;
pub mod node;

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
    /// Task layer → controller: `rgf_msgs/GripperCommand`.
    pub const GRIPPER_COMMAND: &str = "gripper_command";
    /// Controller → task layer: `rgf_msgs/GripperState`, every tick.
    pub const GRIPPER_STATE: &str = "gripper_state";
    /// Task layer in: `rgf_msgs/PickPlaceTask`, the objects to move.
    pub const TASK: &str = "task";
    /// Task layer out: `rgf_msgs/TaskState`, each planner cycle while a task runs.
    pub const TASK_STATE: &str = "task_state";
}
