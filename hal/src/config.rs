//! The HAL configuration (`deploy/dinova/hal.toml`). Units: metres, radians, seconds, unless
//! a field name says otherwise. Every field is required (no silent defaults), and
//! [`HalConfig::validate`] names the field that broke.
//!
//! Why over 600 lines: one struct per hal.toml section with its range checks, kept in one file that
//! mirrors hal.toml (about 850 lines of code, the rest unit tests).

use serde::Deserialize;

mod operator;
pub use operator::OperatorConfig;
mod gripper;
pub use gripper::{GripperConfig, GripperDriver, MockGripperConfig};

/// Error loading or validating the configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// File could not be read.
    #[error("reading {path}: {source}")]
    Io {
        /// path
        path: String,
        /// cause
        source: std::io::Error,
    },
    /// TOML syntax or schema error.
    #[error("parsing hal config: {0}")]
    Parse(#[from] toml::de::Error),
    /// A value is out of its allowed range.
    #[error("hal config field `{field}`: {reason}")]
    Invalid {
        /// dotted field name
        field: &'static str,
        /// what is wrong
        reason: String,
    },
}

impl crate::error::Error for ConfigError {
    fn kind(&self) -> crate::error::ErrorKind {
        crate::error::ErrorKind::Config
    }
}

/// One Puma-driven wheel.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelConfig {
    /// Puma CAN device number, 1..=63.
    pub device: u8,
    /// Mounting direction, +1 or −1 (folded into the gear ratio on the wire).
    pub direction: i8,
}

/// The Dingo-O base over CAN.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DingoConfig {
    /// SocketCAN interface name.
    pub interface: String,
    /// Front-left wheel.
    pub front_left: WheelConfig,
    /// Rear-left wheel.
    pub rear_left: WheelConfig,
    /// Rear-right wheel.
    pub rear_right: WheelConfig,
    /// Front-right wheel.
    pub front_right: WheelConfig,
    /// Motor revolutions per wheel revolution.
    pub gear_ratio: f64,
    /// Encoder lines per motor revolution (CFG_ENC_LINES).
    pub encoder_lines: u16,
    /// Speed-loop gains `[P, I, D]` sent to the Pumas.
    pub speed_gains: [f64; 3],
    /// Wheel radius, m.
    pub wheel_radius_m: f64,
    /// Mecanum k = lx + ly, m.
    pub k_m: f64,
    /// Body velocity limits `[vx m/s, vy m/s, wz rad/s]`.
    pub max_velocity: [f64; 3],
    /// Body acceleration limits `[m/s², m/s², rad/s²]`.
    pub max_acceleration: [f64; 3],
    /// Wheel speeds below this are sent as 0, rad/s.
    pub deadband_rad_s: f64,
    /// No `write` for this long → the driver decelerates to zero by itself, s.
    pub command_timeout_s: f64,
    /// No speed status from a wheel for this long → timeout fault, s.
    pub status_timeout_s: f64,
    /// Longest time the Puma configuration sequence may take at activation, s.
    pub configure_timeout_s: f64,
    /// Period of the exchanges during activate/deactivate, s.
    pub transition_period_s: f64,
}

/// Which driver moves the base, and the ROS 2 topics of the `cmd_vel` driver.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseConfig {
    /// "can": rgf-hal's own Puma driver on `dingo.interface` (Clearpath's base driver must
    /// not run); "cmd_vel": Clearpath's ROS 2 stack drives the Pumas, the controller publishes
    /// `geometry_msgs/Twist` on `cmd_vel_topic` and reads `nav_msgs/Odometry` from
    /// `odom_topic`. Either way `[dingo]`'s limits and timeouts apply.
    pub driver: String,
    /// `geometry_msgs/Twist` out (driver = "cmd_vel").
    pub cmd_vel_topic: String,
    /// `nav_msgs/Odometry` in (driver = "cmd_vel").
    pub odom_topic: String,
}

/// The base driver choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BaseDriver {
    /// The Dingo over SocketCAN ([`crate::dingo::DingoBase`]).
    Can,
    /// Clearpath's ROS 2 stack over `cmd_vel` ([`crate::cmd_vel::CmdVelBase`]).
    CmdVel,
}

impl BaseConfig {
    /// The validated driver choice.
    pub fn driver(&self) -> BaseDriver {
        if self.driver == "cmd_vel" {
            BaseDriver::CmdVel
        } else {
            BaseDriver::Can
        }
    }
}

/// The Kinova Gen3 Lite through ros2_kortex.
///
/// The arm's acceleration limits are not in `hal.toml`: robot.toml's `[limits]
/// acceleration` (joint_1..joint_6) is their only source, handed in when the config is
/// loaded ([`HalConfig::from_file`]).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KinovaConfig {
    /// "trajectory" (joint_trajectory_controller, the default shipped) or "velocity"
    /// (a joint-velocity controller, where the driver offers one).
    pub command_mode: String,
    /// Prefix of the arm's joint names on ROS 2 (ros2_kortex's `prefix` launch argument):
    /// the driver's joints are `<prefix><name>` for the robot model's arm joint names.
    pub joint_prefix: String,
    /// `sensor_msgs/JointState` in (the arm's joint_state_broadcaster).
    pub joint_state_topic: String,
    /// `trajectory_msgs/JointTrajectory` out (command_mode = "trajectory").
    pub trajectory_topic: String,
    /// `std_msgs/Float64MultiArray` out (command_mode = "velocity").
    pub velocity_topic: String,
    /// Joint velocity limits, rad/s.
    pub max_velocity: [f64; 6],
    /// Joint acceleration limits, rad/s², from robot.toml (not read from hal.toml).
    #[serde(skip)]
    pub max_acceleration: [f64; 6],
    /// Lower joint position limits, rad.
    pub position_min: [f64; 6],
    /// Upper joint position limits, rad.
    pub position_max: [f64; 6],
    /// Length of each short position trajectory, s.
    pub trajectory_horizon_s: f64,
    /// Points per trajectory (1..=8).
    pub trajectory_points: usize,
    /// Largest allowed distance between the integrated reference and the measured position
    /// before the reference is pulled back, rad.
    pub max_tracking_error_rad: f64,
    /// No `write` for this long → the driver stops the arm itself, s.
    pub command_timeout_s: f64,
    /// No joint state for this long → timeout fault, s.
    pub state_timeout_s: f64,
    /// Longest wait for the first joint state at activation, s.
    pub activate_timeout_s: f64,
}

/// Simulated base (Pumas on an in-memory bus).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MockBaseConfig {
    /// Motor speed first-order lag, s.
    pub tau_s: f64,
    /// Motor acceleration limit, motor RPM/s.
    pub max_accel_rpm_s: f64,
    /// Speed measurement noise (standard deviation), motor RPM.
    pub speed_noise_rpm: f64,
    /// Bus latency device → host, s.
    pub latency_s: f64,
    /// Probability a host → device frame is lost.
    pub drop_tx: f64,
    /// Probability a device → host frame is lost.
    pub drop_rx: f64,
    /// The simulated Puma's own command timeout, s.
    pub puma_command_timeout_s: f64,
    /// Unsolicited status push period, s (0 = answer requests only).
    pub push_period_s: f64,
}

/// Simulated arm (a simulated joint_trajectory_controller behind the Kinova driver's queues).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MockArmConfig {
    /// Joint velocity first-order lag, s.
    pub tau_s: f64,
    /// Joint acceleration limit, rad/s².
    pub max_acceleration: f64,
    /// Position-error gain of the simulated trajectory tracking, 1/s.
    pub position_gain: f64,
    /// Position measurement noise (standard deviation), rad.
    pub position_noise_rad: f64,
    /// Velocity measurement noise (standard deviation), rad/s.
    pub velocity_noise_rad_s: f64,
    /// Latency of joint states and commands, s.
    pub latency_s: f64,
    /// Joint state publish period, s.
    pub state_period_s: f64,
    /// Initial joint positions, rad.
    pub initial_positions: [f64; 6],
}

/// The mock HAL.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MockConfig {
    /// Seed of every random source in the mock.
    pub seed: u64,
    /// Base simulation.
    pub base: MockBaseConfig,
    /// Arm simulation.
    pub arm: MockArmConfig,
    /// Gripper simulation.
    pub gripper: MockGripperConfig,
    /// Faults the mock injects by itself, for fault drills of the whole process (e.g.
    /// `faults = [{ at_s = 1.0, kind = "panic" }]`); none by default.
    #[serde(default)]
    pub faults: Vec<MockFaultConfig>,
}

/// Most entries in `[mock] faults`.
pub const MAX_MOCK_FAULTS: usize = 8;

/// One scheduled mock fault.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MockFaultConfig {
    /// When, in s after the mock robot's first `read`.
    pub at_s: f64,
    /// What.
    pub kind: MockFaultKind,
}

/// What a scheduled mock fault does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MockFaultKind {
    /// The driver call panics (a stand-in for a bug anywhere on the RT thread).
    Panic,
    /// The driver call never returns (a wedged driver).
    Hang,
    /// The arm stops answering.
    ArmSilent,
    /// The CAN bus goes off.
    BusOff,
}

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

fn check(e: &mut Vec<ConfigError>, ok: bool, field: &'static str, reason: impl Into<String>) {
    if !ok {
        e.push(ConfigError::Invalid {
            field,
            reason: reason.into(),
        });
    }
}

/// An upper bound, checked only for values that passed their lower-bound check (so one
/// bad value gets one message).
fn at_most(e: &mut Vec<ConfigError>, v: &[f64], hi: f64, field: &'static str, unit: &str) {
    if v.iter().any(|x| pos(*x) && *x > hi) {
        check(e, false, field, format!("must be at most {hi} {unit}"));
    }
}

fn pos(x: f64) -> bool {
    x.is_finite() && x > 0.0
}

fn prob(x: f64) -> bool {
    (0.0..=1.0).contains(&x)
}

/// Keys that moved out of `hal.toml`, and where to.
const MOVED: &[(&str, &str, &str, &str)] = &[(
    "kinova",
    "max_acceleration",
    "kinova.max_acceleration",
    "moved to robot.toml: the arm's acceleration limits are robot.toml's [limits] \
     acceleration (joint_1..joint_6), their only source; delete this key from hal.toml",
)];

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

/// A key of `MOVED` in the text, as the error that says where it went.
fn moved_key(s: &str) -> Option<ConfigError> {
    let t = s.parse::<toml::Table>().ok()?;
    MOVED.iter().find_map(|(section, key, field, reason)| {
        t.get(*section)
            .and_then(|v| v.as_table())
            .is_some_and(|v| v.contains_key(*key))
            .then(|| ConfigError::Invalid {
                field,
                reason: (*reason).into(),
            })
    })
}

impl HalConfig {
    /// Parse and validate TOML text. `arm_acceleration`: the arm's acceleration limits
    /// (rad/s², joint_1..joint_6), from the robot model (robot.toml `[limits] acceleration`).
    pub fn from_toml_str(s: &str, arm_acceleration: [f64; 6]) -> Result<Self, ConfigError> {
        // A key that moved gets a message saying where, not just "unknown field".
        if let Some(m) = moved_key(s) {
            return Err(m);
        }
        let mut c: HalConfig = toml::from_str(s)?;
        c.kinova.max_acceleration = arm_acceleration;
        c.validate()?;
        Ok(c)
    }

    /// Read, parse and validate a file, reporting every out-of-range field at once (a file
    /// that does not parse gives its one parse error).
    pub fn load_all(
        path: impl AsRef<std::path::Path>,
        arm_acceleration: [f64; 6],
    ) -> Result<Self, Vec<ConfigError>> {
        let p = path.as_ref();
        let s = std::fs::read_to_string(p).map_err(|source| {
            vec![ConfigError::Io {
                path: p.display().to_string(),
                source,
            }]
        })?;
        if let Some(m) = moved_key(&s) {
            return Err(vec![m]);
        }
        let mut c: HalConfig = toml::from_str(&s).map_err(|e| vec![ConfigError::Parse(e)])?;
        c.kinova.max_acceleration = arm_acceleration;
        let errors = c.errors();
        if errors.is_empty() {
            Ok(c)
        } else {
            Err(errors)
        }
    }

    /// Read, parse and validate a file (see [`HalConfig::from_toml_str`]).
    pub fn from_file(
        path: impl AsRef<std::path::Path>,
        arm_acceleration: [f64; 6],
    ) -> Result<Self, ConfigError> {
        let p = path.as_ref();
        let s = std::fs::read_to_string(p).map_err(|source| ConfigError::Io {
            path: p.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&s, arm_acceleration)
    }

    /// Check every range; the error names the field. The first problem, if any.
    pub fn validate(&self) -> Result<(), ConfigError> {
        match self.errors().into_iter().next() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Every out-of-range field (ranges documented beside each key in hal.toml).
    pub fn errors(&self) -> Vec<ConfigError> {
        let mut errs = Vec::new();
        let e = &mut errs;
        let b = &self.base;
        check(
            e,
            b.driver == "can" || b.driver == "cmd_vel",
            "base.driver",
            "\"can\" or \"cmd_vel\"",
        );
        check(
            e,
            valid_topic(&b.cmd_vel_topic),
            "base.cmd_vel_topic",
            "a ROS 2 topic name",
        );
        check(
            e,
            valid_topic(&b.odom_topic),
            "base.odom_topic",
            "a ROS 2 topic name",
        );
        let d = &self.dingo;
        check(
            e,
            !d.interface.is_empty() && d.interface.len() < 16,
            "dingo.interface",
            "1..15 characters",
        );
        let wheels = [
            ("dingo.front_left", d.front_left),
            ("dingo.rear_left", d.rear_left),
            ("dingo.rear_right", d.rear_right),
            ("dingo.front_right", d.front_right),
        ];
        for (i, (name, w)) in wheels.iter().enumerate() {
            check(
                e,
                (1..=63).contains(&w.device),
                name,
                "device must be 1..=63",
            );
            check(
                e,
                w.direction == 1 || w.direction == -1,
                name,
                "direction must be +1 or -1",
            );
            for (_, o) in &wheels[..i] {
                check(e, o.device != w.device, name, "device number used twice");
            }
        }
        check(e, pos(d.gear_ratio), "dingo.gear_ratio", "must be > 0");
        check(e, d.encoder_lines > 0, "dingo.encoder_lines", "must be > 0");
        check(
            e,
            d.speed_gains
                .iter()
                .all(|g| g.is_finite() && *g >= 0.0 && *g < 32768.0),
            "dingo.speed_gains",
            "0 <= gain < 32768",
        );
        check(
            e,
            pos(d.wheel_radius_m),
            "dingo.wheel_radius_m",
            "must be > 0",
        );
        check(e, pos(d.k_m), "dingo.k_m", "must be > 0");
        check(
            e,
            d.max_velocity.iter().all(|v| pos(*v)),
            "dingo.max_velocity",
            "all > 0",
        );
        check(
            e,
            d.max_acceleration.iter().all(|v| pos(*v)),
            "dingo.max_acceleration",
            "all > 0",
        );
        check(
            e,
            d.deadband_rad_s.is_finite() && d.deadband_rad_s >= 0.0,
            "dingo.deadband_rad_s",
            ">= 0",
        );
        check(
            e,
            pos(d.command_timeout_s),
            "dingo.command_timeout_s",
            "must be > 0",
        );
        check(
            e,
            pos(d.status_timeout_s),
            "dingo.status_timeout_s",
            "must be > 0",
        );
        check(
            e,
            pos(d.configure_timeout_s),
            "dingo.configure_timeout_s",
            "must be > 0",
        );
        check(
            e,
            pos(d.transition_period_s),
            "dingo.transition_period_s",
            "must be > 0",
        );
        // The largest wheel speed must fit the 16.16 RPM set-point (checked only when its
        // inputs are valid: one bad value, one message).
        if pos(d.wheel_radius_m)
            && pos(d.k_m)
            && pos(d.gear_ratio)
            && d.max_velocity.iter().all(|v| pos(*v))
        {
            let m = crate::mecanum::Mecanum {
                r: d.wheel_radius_m,
                k: d.k_m,
            };
            let w = (d.max_velocity[0] + d.max_velocity[1] + d.k_m * d.max_velocity[2]) / m.r;
            let rpm = crate::puma::codec::wheel_rad_s_to_rpm(w, d.gear_ratio);
            check(
                e,
                rpm < 32767.0,
                "dingo.max_velocity",
                format!("needs {rpm:.0} motor RPM, beyond the 16.16 range"),
            );
        }

        let k = &self.kinova;
        check(
            e,
            k.command_mode == "trajectory" || k.command_mode == "velocity",
            "kinova.command_mode",
            "\"trajectory\" or \"velocity\"",
        );
        check(
            e,
            k.joint_prefix
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_'),
            "kinova.joint_prefix",
            "letters, digits and _ only",
        );
        check(
            e,
            valid_topic(&k.joint_state_topic),
            "kinova.joint_state_topic",
            "a ROS 2 topic name",
        );
        check(
            e,
            valid_topic(&k.trajectory_topic),
            "kinova.trajectory_topic",
            "a ROS 2 topic name",
        );
        check(
            e,
            valid_topic(&k.velocity_topic),
            "kinova.velocity_topic",
            "a ROS 2 topic name",
        );
        check(
            e,
            k.max_velocity.iter().all(|v| pos(*v)),
            "kinova.max_velocity",
            "all > 0",
        );
        check(
            e,
            k.max_acceleration.iter().all(|v| pos(*v)),
            "kinova.max_acceleration",
            "all > 0 (robot.toml [limits] acceleration, joint_1..joint_6)",
        );
        for i in 0..6 {
            check(
                e,
                k.position_min[i].is_finite()
                    && k.position_max[i].is_finite()
                    && k.position_min[i] < k.position_max[i],
                "kinova.position_min/position_max",
                format!("joint_{}: need min < max", i + 1),
            );
        }
        check(
            e,
            pos(k.trajectory_horizon_s),
            "kinova.trajectory_horizon_s",
            "must be > 0",
        );
        check(
            e,
            (1..=crate::kinova::MAX_POINTS).contains(&k.trajectory_points),
            "kinova.trajectory_points",
            format!("1..={}", crate::kinova::MAX_POINTS),
        );
        check(
            e,
            pos(k.max_tracking_error_rad),
            "kinova.max_tracking_error_rad",
            "must be > 0",
        );
        check(
            e,
            pos(k.command_timeout_s),
            "kinova.command_timeout_s",
            "must be > 0",
        );
        check(
            e,
            pos(k.state_timeout_s),
            "kinova.state_timeout_s",
            "must be > 0",
        );
        check(
            e,
            pos(k.activate_timeout_s),
            "kinova.activate_timeout_s",
            "must be > 0",
        );

        let b = &self.mock.base;
        check(e, pos(b.tau_s), "mock.base.tau_s", "must be > 0");
        check(
            e,
            pos(b.max_accel_rpm_s),
            "mock.base.max_accel_rpm_s",
            "must be > 0",
        );
        check(
            e,
            b.speed_noise_rpm >= 0.0,
            "mock.base.speed_noise_rpm",
            ">= 0",
        );
        check(
            e,
            b.latency_s >= 0.0 && b.latency_s < 1.0,
            "mock.base.latency_s",
            "0 <= latency < 1",
        );
        check(e, prob(b.drop_tx), "mock.base.drop_tx", "a probability");
        check(e, prob(b.drop_rx), "mock.base.drop_rx", "a probability");
        check(
            e,
            pos(b.puma_command_timeout_s),
            "mock.base.puma_command_timeout_s",
            "must be > 0",
        );
        check(e, b.push_period_s >= 0.0, "mock.base.push_period_s", ">= 0");
        let a = &self.mock.arm;
        check(e, pos(a.tau_s), "mock.arm.tau_s", "must be > 0");
        check(
            e,
            pos(a.max_acceleration),
            "mock.arm.max_acceleration",
            "must be > 0",
        );
        check(e, a.position_gain >= 0.0, "mock.arm.position_gain", ">= 0");
        check(
            e,
            a.position_noise_rad >= 0.0,
            "mock.arm.position_noise_rad",
            ">= 0",
        );
        check(
            e,
            a.velocity_noise_rad_s >= 0.0,
            "mock.arm.velocity_noise_rad_s",
            ">= 0",
        );
        check(
            e,
            a.latency_s >= 0.0 && a.latency_s < 1.0,
            "mock.arm.latency_s",
            "0 <= latency < 1",
        );
        check(
            e,
            pos(a.state_period_s),
            "mock.arm.state_period_s",
            "must be > 0",
        );
        self.physical_ranges(e);
        self.operator.check(e);
        self.gripper_errors(e);
        errs
    }

    /// Upper bounds that make physical sense for this robot (documented in hal.toml), and
    /// the mock's initial positions inside the arm's limits.
    fn physical_ranges(&self, e: &mut Vec<ConfigError>) {
        let d = &self.dingo;
        at_most(e, &[d.gear_ratio], 1000.0, "dingo.gear_ratio", "");
        at_most(e, &[d.wheel_radius_m], 1.0, "dingo.wheel_radius_m", "m");
        at_most(e, &[d.k_m], 5.0, "dingo.k_m", "m");
        at_most(
            e,
            &d.max_velocity[..2],
            5.0,
            "dingo.max_velocity",
            "m/s (vx, vy)",
        );
        at_most(
            e,
            &d.max_velocity[2..],
            10.0,
            "dingo.max_velocity",
            "rad/s (wz)",
        );
        at_most(
            e,
            &d.max_acceleration,
            20.0,
            "dingo.max_acceleration",
            "m/s², rad/s²",
        );
        at_most(
            e,
            &[d.command_timeout_s],
            2.0,
            "dingo.command_timeout_s",
            "s",
        );
        at_most(e, &[d.status_timeout_s], 2.0, "dingo.status_timeout_s", "s");
        at_most(
            e,
            &[d.configure_timeout_s],
            30.0,
            "dingo.configure_timeout_s",
            "s",
        );
        at_most(
            e,
            &[d.transition_period_s],
            0.1,
            "dingo.transition_period_s",
            "s",
        );
        let k = &self.kinova;
        at_most(e, &k.max_velocity, 10.0, "kinova.max_velocity", "rad/s");
        at_most(
            e,
            &[k.trajectory_horizon_s],
            2.0,
            "kinova.trajectory_horizon_s",
            "s",
        );
        at_most(
            e,
            &[k.max_tracking_error_rad],
            1.0,
            "kinova.max_tracking_error_rad",
            "rad",
        );
        at_most(
            e,
            &[k.command_timeout_s],
            2.0,
            "kinova.command_timeout_s",
            "s",
        );
        at_most(e, &[k.state_timeout_s], 2.0, "kinova.state_timeout_s", "s");
        at_most(
            e,
            &[k.activate_timeout_s],
            60.0,
            "kinova.activate_timeout_s",
            "s",
        );
        for i in 0..6 {
            check(
                e,
                k.position_min[i].abs() <= 10.0 && k.position_max[i].abs() <= 10.0,
                "kinova.position_min/position_max",
                format!("joint_{}: limits beyond ±10 rad", i + 1),
            );
        }
        let b = &self.mock.base;
        at_most(e, &[b.tau_s], 10.0, "mock.base.tau_s", "s");
        at_most(
            e,
            &[b.max_accel_rpm_s],
            1e6,
            "mock.base.max_accel_rpm_s",
            "RPM/s",
        );
        check(
            e,
            b.speed_noise_rpm.is_finite() && b.speed_noise_rpm <= 1000.0,
            "mock.base.speed_noise_rpm",
            "must be in [0, 1000] RPM",
        );
        at_most(
            e,
            &[b.puma_command_timeout_s],
            5.0,
            "mock.base.puma_command_timeout_s",
            "s",
        );
        check(
            e,
            b.push_period_s.is_finite() && b.push_period_s <= 1.0,
            "mock.base.push_period_s",
            "must be in [0, 1] s",
        );
        let a = &self.mock.arm;
        at_most(e, &[a.tau_s], 10.0, "mock.arm.tau_s", "s");
        at_most(
            e,
            &[a.max_acceleration],
            1000.0,
            "mock.arm.max_acceleration",
            "rad/s²",
        );
        check(
            e,
            a.position_gain.is_finite() && a.position_gain <= 1000.0,
            "mock.arm.position_gain",
            "must be in [0, 1000] 1/s",
        );
        check(
            e,
            a.position_noise_rad.is_finite()
                && a.position_noise_rad <= 0.1
                && a.velocity_noise_rad_s.is_finite()
                && a.velocity_noise_rad_s <= 1.0,
            "mock.arm.position_noise_rad/velocity_noise_rad_s",
            "must be at most 0.1 rad / 1 rad/s",
        );
        at_most(e, &[a.state_period_s], 1.0, "mock.arm.state_period_s", "s");
        for (i, q) in a.initial_positions.iter().enumerate() {
            check(
                e,
                q.is_finite() && *q >= k.position_min[i] && *q <= k.position_max[i],
                "mock.arm.initial_positions",
                format!(
                    "joint_{} = {q} must be finite and within kinova.position_min/max [{}, {}] rad",
                    i + 1,
                    k.position_min[i],
                    k.position_max[i]
                ),
            );
        }
        check(
            e,
            self.mock.faults.len() <= MAX_MOCK_FAULTS,
            "mock.faults",
            format!("at most {MAX_MOCK_FAULTS} entries"),
        );
        for f in &self.mock.faults {
            check(
                e,
                f.at_s.is_finite() && f.at_s >= 0.0 && f.at_s <= 1e6,
                "mock.faults.at_s",
                format!("{} must be in [0, 1e6] s", f.at_s),
            );
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The arm's acceleration limits from the deployed robot.toml (`[limits] acceleration`,
    /// joint_1..joint_6 are the last six of the nine DoF).
    pub(crate) fn robot_arm_acceleration() -> [f64; 6] {
        let p = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/robot.toml");
        let t: toml::Table = std::fs::read_to_string(p).unwrap().parse().unwrap();
        let a: Vec<f64> = t["limits"]["acceleration"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect();
        a[3..9].try_into().unwrap()
    }

    /// The deployed file.
    pub(crate) fn deployed() -> HalConfig {
        let p = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/hal.toml");
        HalConfig::from_file(p, robot_arm_acceleration()).unwrap()
    }

    #[test]
    fn deployed_config_loads_with_spec_values() {
        let c = deployed();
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
    fn invalid_fields_are_named() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../deploy/dinova/hal.toml"
        ))
        .unwrap();
        let a = robot_arm_acceleration();
        let bad = text.replace("gear_ratio = 24.0", "gear_ratio = -1.0");
        let e = HalConfig::from_toml_str(&bad, a).unwrap_err();
        assert!(e.to_string().contains("dingo.gear_ratio"), "{e}");
        let bad = text.replace("device = 5", "device = 2");
        let e = HalConfig::from_toml_str(&bad, a).unwrap_err();
        assert!(e.to_string().contains("used twice"), "{e}");
        let bad = text.replace("[mock]", "surprise = 1\n[mock]");
        assert!(HalConfig::from_toml_str(&bad, a).is_err());
        let bad = text.replace("driver = \"can\"", "driver = \"ethercat\"");
        let e = HalConfig::from_toml_str(&bad, a).unwrap_err();
        assert!(e.to_string().contains("base.driver"), "{e}");
        let bad = text.replace(
            "joint_state_topic = \"/joint_states\"",
            "joint_state_topic = \"/joint states\"",
        );
        let e = HalConfig::from_toml_str(&bad, a).unwrap_err();
        assert!(e.to_string().contains("kinova.joint_state_topic"), "{e}");
        let mut bad_a = a;
        bad_a[2] = f64::NAN;
        let e = HalConfig::from_toml_str(&text, bad_a).unwrap_err();
        assert!(e.to_string().contains("kinova.max_acceleration"), "{e}");
    }

    #[test]
    fn arm_acceleration_comes_from_the_robot_model_only() {
        let c = deployed();
        assert_eq!(c.kinova.max_acceleration, robot_arm_acceleration());
        // An old hal.toml that still has the key is refused with a pointer to robot.toml.
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../deploy/dinova/hal.toml"
        ))
        .unwrap();
        assert!(!text.contains("\nmax_acceleration = [0.86"));
        let old = text.replace(
            "command_mode = \"trajectory\"",
            "command_mode = \"trajectory\"\nmax_acceleration = [0.86, 0.43, 0.34, 0.86, 8.6, 8.6]",
        );
        let e = HalConfig::from_toml_str(&old, robot_arm_acceleration()).unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("kinova.max_acceleration") && m.contains("robot.toml"),
            "{m}"
        );
    }
}
