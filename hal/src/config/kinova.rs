//! `hal.toml` `[kinova]`: the Kinova Gen3 Lite through ros2_kortex.

use super::{pos, pos_at_most, valid_topic, FileErrors};
use crate::kinova::CommandMode;
use serde::Deserialize;

/// The Kinova Gen3 Lite through ros2_kortex.
///
/// The arm's acceleration and position limits are not in `hal.toml`: robot.toml's `[limits]
/// acceleration` (joint_1..joint_6) and the URDF's `<limit lower upper>` of those joints are
/// their only source, handed in when the config is loaded ([`super::ModelLimits`]).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KinovaConfig {
    /// `"trajectory"` (joint_trajectory_controller, the default shipped) or `"velocity"`
    /// (a joint-velocity controller, where the driver offers one).
    pub command_mode: CommandMode,
    /// Prefix of the arm's joint names on ROS 2 (ros2_kortex's `prefix` launch argument):
    /// the driver's joints are `<prefix><name>` for the robot model's arm joint names.
    /// Letters, digits and `_` only.
    pub joint_prefix: String,
    /// `sensor_msgs/JointState` in (the arm's joint_state_broadcaster), a ROS 2 topic name.
    pub joint_state_topic: String,
    /// `trajectory_msgs/JointTrajectory` out (command_mode = "trajectory"), a ROS 2 topic name.
    pub trajectory_topic: String,
    /// `std_msgs/Float64MultiArray` out (command_mode = "velocity"), a ROS 2 topic name.
    pub velocity_topic: String,
    /// Joint velocity limits, rad/s, each (0, 10]. The arm driver's own limit (it refuses
    /// commands beyond it), stricter than the URDF's on purpose (0.5 against 1.6–3.2 rad/s);
    /// tied to the URDF by the controller's check (`app::cross_check`): at most the URDF's
    /// `<limit velocity>` of each joint.
    pub max_velocity: [f64; 6],
    /// Joint acceleration limits, rad/s²: robot.toml's `[limits] acceleration` of
    /// joint_1..joint_6 (not read from hal.toml).
    #[serde(skip)]
    pub max_acceleration: [f64; 6],
    /// Lower joint position limits, rad: the URDF's `<limit lower>` of joint_1..joint_6 (not
    /// read from hal.toml; the fabric plans to the same limits).
    #[serde(skip)]
    pub position_min: [f64; 6],
    /// Upper joint position limits, rad: the URDF's `<limit upper>` (not read from hal.toml).
    #[serde(skip)]
    pub position_max: [f64; 6],
    /// Length of each short position trajectory, s, (0, 2].
    pub trajectory_horizon_s: f64,
    /// Points per trajectory, 1..=8.
    pub trajectory_points: usize,
    /// Largest allowed distance between the integrated reference and the measured position
    /// before the reference is pulled back, rad, (0, 1].
    pub max_tracking_error_rad: f64,
    /// No `write` for this long → the driver stops the arm itself, s, (0, 2].
    pub command_timeout_s: f64,
    /// No joint state for this long → timeout fault, s, (0, 2].
    pub state_timeout_s: f64,
    /// Longest wait for the first joint state at activation, s, (0, 60].
    pub activate_timeout_s: f64,
}

impl KinovaConfig {
    /// Every out-of-range field of `[kinova]`, added to `e` (one bad value, one message).
    pub(super) fn check(&self, e: &mut FileErrors<'_>) {
        let k = self;
        e.check(
            k.joint_prefix
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_'),
            "kinova.joint_prefix",
            "letters, digits and _ only",
        );
        for (field, name) in [
            ("kinova.joint_state_topic", &k.joint_state_topic),
            ("kinova.trajectory_topic", &k.trajectory_topic),
            ("kinova.velocity_topic", &k.velocity_topic),
        ] {
            e.check(valid_topic(name), field, "a ROS 2 topic name");
        }
        e.check(
            k.max_velocity.iter().all(|v| pos(*v)),
            "kinova.max_velocity",
            "all > 0",
        );
        super::at_most(e, &k.max_velocity, 10.0, "kinova.max_velocity", "rad/s");
        pos_at_most(
            e,
            k.trajectory_horizon_s,
            2.0,
            "kinova.trajectory_horizon_s",
            "s",
        );
        e.check(
            (1..=crate::kinova::MAX_POINTS).contains(&k.trajectory_points),
            "kinova.trajectory_points",
            format!(
                "{} must be in 1..={}",
                k.trajectory_points,
                crate::kinova::MAX_POINTS
            ),
        );
        pos_at_most(
            e,
            k.max_tracking_error_rad,
            1.0,
            "kinova.max_tracking_error_rad",
            "rad",
        );
        for (v, field, hi) in [
            (k.command_timeout_s, "kinova.command_timeout_s", 2.0),
            (k.state_timeout_s, "kinova.state_timeout_s", 2.0),
            (k.activate_timeout_s, "kinova.activate_timeout_s", 60.0),
        ] {
            pos_at_most(e, v, hi, field, "s");
        }
    }
}
