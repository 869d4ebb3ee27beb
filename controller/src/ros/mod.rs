//! The controller's side of the ROS 2 link (feature `ros2`): validation and time conversion
//! of the messages into the loop's types ([`convert`]), the controller's bridge thread
//! ([`bridge`]) and the operator's safety inputs ([`operator`]). Message types, node and
//! QoS helpers and the drivers' ROS 2 halves are the `rgf_ros` crate's.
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
//! | `gripper_command` | `rgf_msgs/GripperCommand` | reliable, keep-last 10 | in |
//! | `gripper_state` | `rgf_msgs/GripperState` | best effort, keep-last 1 | out |
//!
//! With `--hal dingo-kinova` the same thread also serves the drivers ([`rgf_ros::hw`]; topic names
//! from `hal.toml`): the arm's `sensor_msgs/JointState` in (best effort) and
//! `trajectory_msgs/JointTrajectory` or `std_msgs/Float64MultiArray` out (reliable), and
//! with `base.driver = "cmd_vel"` `geometry_msgs/Twist` out (reliable) and
//! `nav_msgs/Odometry` in (best effort). The gripper's `control_msgs/action/GripperCommand`
//! client is [`rgf_ros::gripper`] (hal.toml `[gripper]`, `driver = "kortex"`), served by the same
//! thread; the task layer's `gripper_command` / `gripper_state` are [`gripper`].
//!
//! Always, the operator's safety inputs ([`operator`], names from `hal.toml` `[operator]`):
//! the e-stop `std_msgs/Bool` in (latched or best effort), an optional heartbeat
//! (`std_msgs/Header`) in, ros2_kortex's fault state `example_interfaces/Bool` in, and the
//! `std_srvs/srv/Trigger` services `pause`, `resume` and `reset_fault` (the last forwarded
//! to ros2_kortex's `example_interfaces/srv/Trigger` `reset_fault`).

pub mod bridge;
pub mod convert;
pub mod gripper;
pub mod operator;
