//! `hal.toml` `[gripper]` and `[mock.gripper]`: the Gen3 Lite's gripper through ros2_kortex's
//! `control_msgs/action/GripperCommand` server, and the simulated one. Ranges are checked
//! in [`HalConfig::gripper_errors`], every error at once, as for the other sections.

use super::{at_most, pos, valid_topic, FileErrors, HalConfig};
use serde::Deserialize;

/// The gripper through ros2_kortex (`gripper.driver = "kortex"`) or simulated (`"mock"`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperConfig {
    /// "kortex": the `GripperCommand` action server `action` (ros2_kortex's
    /// `gen3_lite_2f_gripper_controller`); "mock": the simulated gripper of `[mock.gripper]`
    /// (e.g. a robot without its gripper). The controller drives it in its loop
    /// (`rgf_controller::rt::gripper`); whatever this says, a mock robot gets the mock
    /// gripper.
    pub driver: GripperDriver,
    /// The action's name (absolute, or under the robot's namespace without a leading `/`).
    pub action: String,
    /// The finger joint in `kinova.joint_state_topic` (prefixed with `kinova.joint_prefix`),
    /// whose position is the gripper's measured position.
    pub joint: String,
    /// The joint's angle when closed (command 1), rad; open (command 0) is 0 rad.
    pub closed_position_rad: f64,
    /// `GripperCommand.max_effort` sent for an effort of 1 (the fraction scales it).
    pub max_effort_full: f64,
    /// Stalled this far (stroke fraction) short of a closing target: an object is held.
    pub held_margin: f64,
    /// Held fingers closing this much further (stroke fraction): the object slipped out.
    pub slip_tolerance: f64,
    /// A goal neither accepted nor rejected within this: timeout fault, s.
    pub accept_timeout_s: f64,
    /// A goal not finished within this: timeout fault, s.
    pub goal_timeout_s: f64,
    /// No finger position for this long: timeout fault, s.
    pub state_timeout_s: f64,
    /// Longest wait for the first finger position at activation, s.
    pub activate_timeout_s: f64,
}

/// The gripper driver choice (`gripper.driver`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GripperDriver {
    /// ros2_kortex's `GripperCommand` action ([`crate::gripper::KortexGripper`] + the
    /// controller's ROS 2 side).
    Kortex,
    /// The simulated gripper ([`crate::mock::gripper::MockGripper`]).
    Mock,
}

/// The simulated gripper: ros2_kortex's `GripperActionController` (position interface,
/// `allow_stalling: true`) over two fingers closing on an object.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MockGripperConfig {
    /// Finger joint speed, rad/s.
    pub speed_rad_s: f64,
    /// Finger gap when fully open, m (closed: 0); an object of width w stops the fingers at
    /// the fraction 1 − w / open_width_m of the stroke.
    pub open_width_m: f64,
    /// The simulated controller's goal tolerance, rad.
    pub goal_tolerance_rad: f64,
    /// Not moving (below `stall_velocity_rad_s`) for this long, short of the goal: stalled, s.
    pub stall_timeout_s: f64,
    /// Speed below which the fingers count as not moving, rad/s.
    pub stall_velocity_rad_s: f64,
    /// One-way latency of goals, results and joint states, s.
    pub latency_s: f64,
    /// Finger position publish period, s.
    pub state_period_s: f64,
    /// Position at start, stroke fraction (0 open .. 1 closed).
    pub initial_position: f64,
}

impl HalConfig {
    /// Every out-of-range field of `[gripper]` and `[mock.gripper]`.
    pub(super) fn gripper_errors(&self, e: &mut FileErrors<'_>) {
        let g = &self.gripper;
        e.check(
            valid_topic(&g.action),
            "gripper.action",
            "a ROS 2 action name",
        );
        e.check(
            !g.joint.is_empty()
                && g.joint
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_'),
            "gripper.joint",
            "a joint name: letters, digits and _",
        );
        let positive = [
            (
                g.closed_position_rad,
                "gripper.closed_position_rad",
                3.2,
                "rad",
            ),
            (g.max_effort_full, "gripper.max_effort_full", 1000.0, ""),
            (
                g.held_margin,
                "gripper.held_margin",
                0.5,
                "(stroke fraction)",
            ),
            (
                g.slip_tolerance,
                "gripper.slip_tolerance",
                0.5,
                "(stroke fraction)",
            ),
            (g.accept_timeout_s, "gripper.accept_timeout_s", 10.0, "s"),
            (g.goal_timeout_s, "gripper.goal_timeout_s", 60.0, "s"),
            (g.state_timeout_s, "gripper.state_timeout_s", 5.0, "s"),
            (
                g.activate_timeout_s,
                "gripper.activate_timeout_s",
                60.0,
                "s",
            ),
        ];
        let m = &self.mock.gripper;
        let mock_positive = [
            (m.speed_rad_s, "mock.gripper.speed_rad_s", 100.0, "rad/s"),
            (m.open_width_m, "mock.gripper.open_width_m", 0.5, "m"),
            (
                m.goal_tolerance_rad,
                "mock.gripper.goal_tolerance_rad",
                0.5,
                "rad",
            ),
            (m.stall_timeout_s, "mock.gripper.stall_timeout_s", 10.0, "s"),
            (
                m.stall_velocity_rad_s,
                "mock.gripper.stall_velocity_rad_s",
                1.0,
                "rad/s",
            ),
            (m.state_period_s, "mock.gripper.state_period_s", 1.0, "s"),
        ];
        for (v, field, hi, unit) in positive.into_iter().chain(mock_positive) {
            e.check(pos(v), field, "must be > 0");
            at_most(e, &[v], hi, field, unit);
        }
        e.check(
            m.latency_s >= 0.0 && m.latency_s < 1.0,
            "mock.gripper.latency_s",
            "0 <= latency < 1",
        );
        e.check(
            (0.0..=1.0).contains(&m.initial_position),
            "mock.gripper.initial_position",
            "a stroke fraction in [0, 1]",
        );
        // Cross-checks, only when their inputs are valid (one bad value, one message).
        let closed_ok = pos(g.closed_position_rad) && g.closed_position_rad <= 3.2;
        if closed_ok && pos(m.goal_tolerance_rad) && pos(g.held_margin) {
            e.check(
                m.goal_tolerance_rad / g.closed_position_rad < g.held_margin,
                "gripper.held_margin",
                format!(
                    "must exceed the goal tolerance as a stroke fraction ({:.4}): a goal \
                     reached within tolerance would count as held",
                    m.goal_tolerance_rad / g.closed_position_rad
                ),
            );
        }
        if closed_ok && pos(g.goal_timeout_s) && pos(m.stall_timeout_s) && pos(m.speed_rad_s) {
            let stroke_s = g.closed_position_rad / m.speed_rad_s;
            e.check(
                m.stall_timeout_s + stroke_s < g.goal_timeout_s,
                "mock.gripper.stall_timeout_s",
                format!(
                    "a full stroke ({stroke_s:.2} s) plus the stall timeout must be shorter \
                     than gripper.goal_timeout_s"
                ),
            );
        }
        if pos(g.accept_timeout_s) && pos(g.goal_timeout_s) {
            e.check(
                g.accept_timeout_s < g.goal_timeout_s,
                "gripper.accept_timeout_s",
                "must be shorter than gripper.goal_timeout_s",
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::config::tests::{deployed, deployed_text, errors_of};
    use crate::config::{GripperDriver, HalConfig, ModelLimits};

    #[test]
    fn deployed_gripper_is_ros2_kortex_gen3_lite() {
        let g = deployed().gripper;
        assert_eq!(g.driver, GripperDriver::Kortex);
        assert_eq!(g.action, "/gen3_lite_2f_gripper_controller/gripper_cmd");
        assert_eq!(g.joint, "right_finger_bottom_joint");
        assert_eq!(g.closed_position_rad, 0.81);
    }

    #[test]
    fn every_gripper_error_at_once_each_named() {
        let text = deployed_text()
            .replace("held_margin = 0.03", "held_margin = 0.005")
            .replace("goal_timeout_s = 5.0", "goal_timeout_s = -1.0")
            .replace("speed_rad_s = 0.6", "speed_rad_s = 0.0")
            .replace("initial_position = 0.0", "initial_position = 1.5")
            .replace(
                "action = \"/gen3_lite_2f_gripper_controller/gripper_cmd\"",
                "action = \"/gripper cmd\"",
            );
        let p = std::env::temp_dir().join(format!("rgf-hal-gripper-{}.toml", std::process::id()));
        std::fs::write(&p, text).unwrap();
        let errs = HalConfig::load(&p, &ModelLimits::dinova()).unwrap_err();
        std::fs::remove_file(&p).unwrap();
        let file = p.display().to_string();
        let all: Vec<String> = errs.iter().map(|e| e.to_string()).collect();
        for field in [
            "gripper.action",
            "gripper.held_margin",
            "gripper.goal_timeout_s",
            "mock.gripper.speed_rad_s",
            "mock.gripper.initial_position",
        ] {
            assert!(
                all.iter()
                    .any(|m| m.starts_with(&format!("{file}: {field}: "))),
                "{field} missing from {all:#?}"
            );
        }
        // One bad value, one message (no cross-check on top of a range error).
        assert_eq!(
            all.iter()
                .filter(|m| m.contains(" gripper.goal_timeout_s: "))
                .count(),
            1,
            "{all:#?}"
        );
        let text =
            deployed_text().replace("closed_position_rad = 0.81", "closed_position_rad = 7.0");
        assert_eq!(
            errors_of(&text),
            ["hal.toml: gripper.closed_position_rad: must be at most 3.2 rad"]
        );
        // A missing section is refused by name.
        let text = deployed_text().replace("[mock.gripper]", "[mock.grabber]");
        let e = errors_of(&text);
        assert!(e[0].contains("grabber"), "{e:?}");
    }
}
