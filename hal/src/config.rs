//! The HAL configuration (`deploy/dinova/hal.toml`). Units: metres, radians, seconds, unless
//! a field name says otherwise. Every field is required (no silent defaults); each key's
//! range is written beside it, in hal.toml and in its field's doc comment. One struct per
//! hal.toml section, each in its own file with its checks (`base.rs`: `[base]`, `[dingo]`;
//! `kinova.rs`; `gripper.rs`: `[gripper]`, `[mock.gripper]`; `mock.rs`; `operator.rs`);
//! [`HalConfig::validate`] reports every error at once, each naming the file and the field
//! ([`ConfigError`], the configuration error of every crate, is in `error.rs`).
//!
//! What the robot model already says is not repeated here: the drivers' acceleration limits
//! (robot.toml `[limits] acceleration`) and the arm's position limits (the URDF's `<limit>`)
//! are handed in at load ([`ModelLimits`]). The limits that stay (`dingo.max_velocity`,
//! `kinova.max_velocity`) are the drivers' own, a different quantity from the model's; the
//! controller's check ties each to the model's (they may only be stricter).

use serde::Deserialize;

mod base;
pub use base::{BaseConfig, BaseDriver, DingoConfig, WheelConfig};
mod error;
pub use error::{
    parse_toml, parse_toml_all, read_text, show_number, validated, ConfigError, ConfigErrors,
    FileErrors,
};
mod gripper;
pub use gripper::{GripperConfig, GripperDriver, MockGripperConfig};
mod kinova;
pub use kinova::KinovaConfig;
mod mock;
pub use mock::{
    MockArmConfig, MockBaseConfig, MockConfig, MockFaultConfig, MockFaultKind, MAX_MOCK_FAULTS,
};
mod operator;
pub use operator::{EstopQos, OperatorConfig, ServiceMapping};

/// The whole `hal.toml`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HalConfig {
    /// Base driver choice.
    pub base: BaseConfig,
    /// Dingo base.
    pub dingo: DingoConfig,
    /// Kinova arm.
    pub kinova: KinovaConfig,
    /// The gripper.
    pub gripper: GripperConfig,
    /// Mock HAL.
    pub mock: MockConfig,
    /// The operator's safety inputs (e-stop, heartbeat, arm fault, services).
    pub operator: OperatorConfig,
}

/// What the drivers take from the robot model instead of `hal.toml` (one source of truth):
/// the controller builds it from its robot model (`rgf_controller::model::Model`: robot.toml
/// and the URDF it names), which has checked each value; the controller's cross-check
/// (`rgf_controller::app`) refuses arm joints without finite position limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelLimits {
    /// robot.toml `[limits] acceleration` of base_x, base_y, base_yaw (m/s², m/s², rad/s²):
    /// the base drivers ramp their body-frame reference at these ([`DingoConfig::max_acceleration`]).
    pub base_acceleration: [f64; 3],
    /// robot.toml `[limits] acceleration` of joint_1..joint_6 (rad/s²):
    /// [`KinovaConfig::max_acceleration`].
    pub arm_acceleration: [f64; 6],
    /// The URDF's `<limit lower>` of joint_1..joint_6 (rad): [`KinovaConfig::position_min`].
    pub arm_position_min: [f64; 6],
    /// The URDF's `<limit upper>` of joint_1..joint_6 (rad): [`KinovaConfig::position_max`].
    pub arm_position_max: [f64; 6],
}

impl ModelLimits {
    /// Placeholders for checking a `hal.toml` whose robot model could not be loaded (its
    /// errors are reported already): unit accelerations, unbounded positions.
    pub fn unknown() -> Self {
        Self {
            base_acceleration: [1.0; 3],
            arm_acceleration: [1.0; 6],
            arm_position_min: [f64::NEG_INFINITY; 6],
            arm_position_max: [f64::INFINITY; 6],
        }
    }

    /// The deployed robot model's values (`deploy/dinova/robot.toml` and its URDF), for the
    /// HAL's own tests and examples, which cannot load the model (rgf-controller does; its
    /// test `model_limits_are_the_deployed_models` checks that these are its values). Not
    /// for a running controller: it derives them from the model it loaded.
    pub fn dinova() -> Self {
        Self {
            base_acceleration: [1.0, 1.0, 2.0],
            arm_acceleration: [0.86, 0.43, 0.34, 0.86, 8.6, 8.6],
            arm_position_min: [-2.6896, -2.6197, -2.6197, -2.6002, -2.5302, -2.6002],
            arm_position_max: [2.6896, 2.6197, 2.6197, 2.6002, 2.5302, 2.6002],
        }
    }
}

fn pos(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

/// An upper bound, checked only for values that passed their lower-bound check (so one
/// bad value gets one message).
fn at_most(e: &mut FileErrors<'_>, v: &[f64], hi: f64, field: &str, unit: &str) {
    if v.iter().any(|x| pos(*x) && *x > hi) {
        e.invalid(
            field,
            format!("must be at most {hi} {unit}").trim_end().to_owned(),
        );
    }
}

/// `v` in (0, `hi`]: "must be > 0", or (for a positive value) "must be at most `hi`".
fn pos_at_most(e: &mut FileErrors<'_>, v: f64, hi: f64, field: &str, unit: &str) {
    e.check(pos(v), field, "must be > 0");
    at_most(e, &[v], hi, field, unit);
}

/// Whether `name` is a valid ROS 2 topic name: absolute (`/a/b`) or relative (`a/b`, under
/// the controller's namespace); tokens of letters, digits and `_`, not starting with a digit.
pub fn valid_topic(name: &str) -> bool {
    let rel = name.strip_prefix('/').unwrap_or(name);
    !rel.is_empty()
        && rel.split('/').all(|t| {
            !t.is_empty()
                && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                && !t.starts_with(|c: char| c.is_ascii_digit())
        })
}

/// Keys that moved out of `hal.toml`, and where to.
const MOVED: &[(&str, &str, &str)] = &[
    (
        "kinova",
        "max_acceleration",
        "moved to robot.toml: the arm's acceleration limits are robot.toml's [limits] \
         acceleration (joint_1..joint_6), their only source; delete this key from hal.toml",
    ),
    (
        "kinova",
        "position_min",
        "moved to the URDF: the arm driver's position limits are the URDF's <limit lower> of \
         joint_1..joint_6, their only source; delete this key from hal.toml",
    ),
    (
        "kinova",
        "position_max",
        "moved to the URDF: the arm driver's position limits are the URDF's <limit upper> of \
         joint_1..joint_6, their only source; delete this key from hal.toml",
    ),
    (
        "dingo",
        "max_acceleration",
        "moved to robot.toml: the base driver's acceleration limits are robot.toml's [limits] \
         acceleration (base_x, base_y, base_yaw), their only source; delete this key from hal.toml",
    ),
];

/// Every key of `MOVED` in the text, each as the error that says where it went.
fn moved_keys(text: &str, e: &mut FileErrors<'_>) {
    let Ok(t) = text.parse::<toml::Table>() else {
        return;
    };
    for (section, key, reason) in MOVED {
        if t.get(*section)
            .and_then(|v| v.as_table())
            .is_some_and(|v| v.contains_key(*key))
        {
            e.invalid(format!("{section}.{key}"), *reason);
        }
    }
}

impl HalConfig {
    /// Parses and checks TOML text, the contents of `file`; `model`: what the drivers take
    /// from the robot model. Every error: a key that moved out of hal.toml (each), else the
    /// parse errors ([`parse_toml_all`]) and every out-of-range field.
    pub fn from_toml_str(
        text: &str,
        file: &str,
        model: &ModelLimits,
    ) -> Result<Self, ConfigErrors> {
        let mut all = ConfigErrors::new();
        // A key that moved gets a message saying where, not just "unknown field".
        moved_keys(text, &mut all.file(file));
        if !all.is_empty() {
            return Err(all);
        }
        let Some(mut c) = parse_toml_all::<HalConfig>(text, file, &mut all) else {
            return Err(all);
        };
        c.dingo.max_acceleration = model.base_acceleration;
        c.kinova.max_acceleration = model.arm_acceleration;
        c.kinova.position_min = model.arm_position_min;
        c.kinova.position_max = model.arm_position_max;
        c.check(&mut all.file(file));
        all.into_result(c)
    }

    /// Reads, parses and checks a file (see [`HalConfig::from_toml_str`]).
    pub fn load(
        path: impl AsRef<std::path::Path>,
        model: &ModelLimits,
    ) -> Result<Self, ConfigErrors> {
        let p = path.as_ref();
        let text = read_text(p)?;
        Self::from_toml_str(&text, &p.display().to_string(), model)
    }

    /// Every out-of-range field (ranges documented beside each key in hal.toml), added to `e`.
    pub fn check(&self, e: &mut FileErrors<'_>) {
        self.base.check(e);
        self.dingo.check(e);
        self.kinova.check(e);
        self.mock
            .check(e, &self.kinova.position_min, &self.kinova.position_max);
        self.operator.check(e);
        self.gripper_errors(e);
    }

    /// Every out-of-range field, each naming `file` and the field.
    pub fn validate(&self, file: &str) -> Result<(), ConfigErrors> {
        validated(file, |e| self.check(e))
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) const HAL_TOML: &str =
        concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/hal.toml");

    /// The deployed file's text.
    pub(crate) fn deployed_text() -> String {
        std::fs::read_to_string(HAL_TOML).unwrap()
    }

    /// The deployed file, with the deployed model's limits.
    pub(crate) fn deployed() -> HalConfig {
        HalConfig::load(HAL_TOML, &ModelLimits::dinova()).unwrap()
    }

    /// Every error of `text`, one string each.
    pub(crate) fn errors_of(text: &str) -> Vec<String> {
        HalConfig::from_toml_str(text, "hal.toml", &ModelLimits::dinova())
            .unwrap_err()
            .iter()
            .map(|e| e.to_string())
            .collect()
    }

    #[test]
    fn model_limits_dinova_are_the_deployed_files() {
        // robot.toml [limits] acceleration: base_x, base_y, base_yaw, joint_1..joint_6.
        let p = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/robot.toml");
        let t: toml::Table = std::fs::read_to_string(p).unwrap().parse().unwrap();
        let a: Vec<f64> = t["limits"]["acceleration"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect();
        let m = ModelLimits::dinova();
        assert_eq!(a[..3], m.base_acceleration);
        assert_eq!(a[3..], m.arm_acceleration);
        // The URDF's <limit lower upper> of joint_1..joint_6.
        let p = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../deploy/dinova/dingo_kinova.urdf"
        );
        let urdf = std::fs::read_to_string(p).unwrap();
        for j in 0..6 {
            let at = urdf
                .find(&format!("<joint name=\"joint_{}\"", j + 1))
                .unwrap();
            let limit = &urdf[at + urdf[at..].find("<limit").unwrap()..];
            let attr = |name: &str| -> f64 {
                let v = &limit[limit.find(&format!("{name}=\"")).unwrap() + name.len() + 2..];
                v[..v.find('"').unwrap()].parse().unwrap()
            };
            assert_eq!(attr("lower"), m.arm_position_min[j], "joint_{}", j + 1);
            assert_eq!(attr("upper"), m.arm_position_max[j], "joint_{}", j + 1);
        }
    }

    #[test]
    fn deployed_config_loads_with_spec_values() {
        let c = deployed();
        assert_eq!(c.base.driver, BaseDriver::Can);
        assert_eq!(
            c.kinova.command_mode,
            crate::kinova::CommandMode::Trajectory
        );
        assert_eq!(
            c.dingo.front_left,
            WheelConfig {
                device: 2,
                direction: 1
            }
        );
        assert_eq!(
            c.dingo.front_right,
            WheelConfig {
                device: 3,
                direction: -1
            }
        );
        assert_eq!(
            c.dingo.rear_left,
            WheelConfig {
                device: 4,
                direction: 1
            }
        );
        assert_eq!(
            c.dingo.rear_right,
            WheelConfig {
                device: 5,
                direction: -1
            }
        );
        assert_eq!(c.dingo.gear_ratio, 24.0);
        assert_eq!(c.dingo.encoder_lines, 10);
        assert_eq!(c.dingo.wheel_radius_m, 0.05);
    }

    #[test]
    fn invalid_fields_are_named_with_their_file() {
        let text = deployed_text();
        let bad = text.replace("gear_ratio = 24.0", "gear_ratio = -1.0");
        assert_eq!(errors_of(&bad), ["hal.toml: dingo.gear_ratio: must be > 0"]);
        let bad = text.replace("device = 5", "device = 2");
        let e = errors_of(&bad);
        assert!(
            e[0].starts_with("hal.toml: dingo.rear_right.device: device number 2 used twice"),
            "{e:?}"
        );
        let bad = text.replace("[mock]", "surprise = 1\n[mock]");
        let e = errors_of(&bad);
        assert!(
            e[0].starts_with("hal.toml: gripper.surprise: unknown field `surprise`"),
            "{e:?}"
        );
        let bad = text.replace(
            "joint_state_topic = \"/joint_states\"",
            "joint_state_topic = \"/joint states\"",
        );
        assert_eq!(
            errors_of(&bad),
            ["hal.toml: kinova.joint_state_topic: a ROS 2 topic name"]
        );
    }

    #[test]
    fn a_value_not_among_the_choices_names_its_field_and_line() {
        let text = deployed_text();
        for (from, to, field) in [
            ("driver = \"can\"", "driver = \"ethercat\"", "base.driver"),
            (
                "command_mode = \"trajectory\"",
                "command_mode = \"torque\"",
                "kinova.command_mode",
            ),
            (
                "driver = \"kortex\"",
                "driver = \"robotiq\"",
                "gripper.driver",
            ),
            (
                "estop_qos = \"latched\"",
                "estop_qos = \"reliable\"",
                "operator.estop_qos",
            ),
            (
                "service_mapping = \"enhanced\"",
                "service_mapping = \"zenoh\"",
                "operator.service_mapping",
            ),
        ] {
            // With a range error too: both are reported.
            let bad = text
                .replace(from, to)
                .replace("wheel_radius_m = 0.05", "wheel_radius_m = 0.0");
            assert_ne!(bad, text, "{from}");
            let e = errors_of(&bad);
            assert_eq!(e.len(), 2, "{e:?}");
            assert_eq!(e[1], "hal.toml: dingo.wheel_radius_m: must be > 0");
            assert!(
                e[0].starts_with(&format!("hal.toml: {field}: unknown variant"))
                    && e[0].contains("(line "),
                "{e:?}"
            );
        }
    }

    #[test]
    fn every_error_at_once() {
        let bad = deployed_text()
            .replace("wheel_radius_m = 0.05", "wheel_radius_m = 0.0")
            .replace("command_timeout_s = 0.2 ", "command_timeout_s = 1e300 ")
            .replace("tau_s = 0.05", "tau_s = -1.0")
            .replace(
                "initial_positions = [0.0, -0.28, 1.3, 0.0, 0.0, 0.0]",
                "initial_positions = [0.0, -0.28, 3.0, 0.0, 0.0, 0.0]",
            );
        let e = errors_of(&bad);
        assert_eq!(
            e,
            [
                "hal.toml: dingo.wheel_radius_m: must be > 0",
                "hal.toml: kinova.command_timeout_s: must be at most 2 s",
                "hal.toml: mock.base.tau_s: must be > 0",
                "hal.toml: mock.arm.initial_positions[2]: joint_3 = 3 must be finite and within \
                 the arm's position limits (the URDF's) [-2.6197, 2.6197] rad",
            ]
        );
    }

    #[test]
    fn limits_come_from_the_robot_model_only() {
        let c = deployed();
        let m = ModelLimits::dinova();
        assert_eq!(c.kinova.max_acceleration, m.arm_acceleration);
        assert_eq!(c.kinova.position_min, m.arm_position_min);
        assert_eq!(c.kinova.position_max, m.arm_position_max);
        assert_eq!(c.dingo.max_acceleration, m.base_acceleration);
        // An old hal.toml that still has the keys is refused with a pointer to their source.
        let text = deployed_text();
        for key in ["position_min", "position_max", "max_acceleration = [1.0"] {
            assert!(!text.contains(&format!("\n{key}")), "{key}");
        }
        let old = text
            .replace(
                "command_mode = \"trajectory\"",
                "command_mode = \"trajectory\"\nmax_acceleration = [0.86, 0.43, 0.34, 0.86, 8.6, 8.6]\n\
                 position_min = [-2.6896, -2.6197, -2.6197, -2.6002, -2.5302, -2.6002]",
            )
            .replace("k_m = 0.4954", "k_m = 0.4954\nmax_acceleration = [1.0, 1.0, 2.0]");
        let e = errors_of(&old);
        assert_eq!(e.len(), 3, "{e:?}");
        assert!(e[0].starts_with("hal.toml: kinova.max_acceleration: moved to robot.toml"));
        assert!(e[1].starts_with("hal.toml: kinova.position_min: moved to the URDF"));
        assert!(e[2].starts_with("hal.toml: dingo.max_acceleration: moved to robot.toml"));
    }
}
