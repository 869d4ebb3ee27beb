//! `hal.toml` `[mock]`, `[mock.base]` and `[mock.arm]`: the simulated robot (`[mock.gripper]`
//! is in `gripper.rs`) and the faults it injects by itself.

use super::{pos_at_most, FileErrors, MockGripperConfig};
use serde::Deserialize;

/// Simulated base (Pumas on an in-memory bus).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MockBaseConfig {
    /// Motor speed first-order lag, s, (0, 10].
    pub tau_s: f64,
    /// Motor acceleration limit, motor RPM/s, (0, 1e6].
    pub max_accel_rpm_s: f64,
    /// Speed measurement noise (standard deviation), motor RPM, [0, 1000].
    pub speed_noise_rpm: f64,
    /// Bus latency device → host, s, [0, 1).
    pub latency_s: f64,
    /// Probability a host → device frame is lost, [0, 1].
    pub drop_tx: f64,
    /// Probability a device → host frame is lost, [0, 1].
    pub drop_rx: f64,
    /// The simulated Puma's own command timeout, s, (0, 5].
    pub puma_command_timeout_s: f64,
    /// Unsolicited status push period, s (0 = answer requests only), [0, 1].
    pub push_period_s: f64,
}

/// Simulated arm (a simulated joint_trajectory_controller behind the Kinova driver's queues).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MockArmConfig {
    /// Joint velocity first-order lag, s, (0, 10].
    pub tau_s: f64,
    /// Joint acceleration limit, rad/s², (0, 1000].
    pub max_acceleration: f64,
    /// Position-error gain of the simulated trajectory tracking, 1/s, [0, 1000].
    pub position_gain: f64,
    /// Position measurement noise (standard deviation), rad, [0, 0.1].
    pub position_noise_rad: f64,
    /// Velocity measurement noise (standard deviation), rad/s, [0, 1].
    pub velocity_noise_rad_s: f64,
    /// Latency of joint states and commands, s, [0, 1).
    pub latency_s: f64,
    /// Joint state publish period, s, (0, 1].
    pub state_period_s: f64,
    /// Initial joint positions, rad: finite and within the arm's position limits (the URDF's).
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
    /// `faults = [{ at_s = 1.0, kind = "panic" }]`); none by default; at most
    /// [`MAX_MOCK_FAULTS`].
    #[serde(default)]
    pub faults: Vec<MockFaultConfig>,
}

/// Most entries in `[mock] faults`.
pub const MAX_MOCK_FAULTS: usize = 8;

/// One scheduled mock fault.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MockFaultConfig {
    /// When, in s after the mock robot's first `read`, [0, 1e6].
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

fn latency(e: &mut FileErrors<'_>, v: f64, field: &str) {
    e.check((0.0..1.0).contains(&v), field, "0 <= latency < 1");
}

fn in_range(e: &mut FileErrors<'_>, v: f64, hi: f64, field: &str, unit: &str) {
    e.check(
        v.is_finite() && (0.0..=hi).contains(&v),
        field,
        format!("must be in [0, {hi}] {unit}"),
    );
}

impl MockConfig {
    /// Every out-of-range field of `[mock]`, `[mock.base]` and `[mock.arm]`, added to `e`;
    /// `position_min`/`position_max`: the arm's position limits, for `initial_positions`.
    pub(super) fn check(
        &self,
        e: &mut FileErrors<'_>,
        position_min: &[f64; 6],
        position_max: &[f64; 6],
    ) {
        let b = &self.base;
        pos_at_most(e, b.tau_s, 10.0, "mock.base.tau_s", "s");
        pos_at_most(
            e,
            b.max_accel_rpm_s,
            1e6,
            "mock.base.max_accel_rpm_s",
            "RPM/s",
        );
        in_range(
            e,
            b.speed_noise_rpm,
            1000.0,
            "mock.base.speed_noise_rpm",
            "RPM",
        );
        latency(e, b.latency_s, "mock.base.latency_s");
        let prob = |x: f64| (0.0..=1.0).contains(&x);
        e.check(prob(b.drop_tx), "mock.base.drop_tx", "a probability");
        e.check(prob(b.drop_rx), "mock.base.drop_rx", "a probability");
        pos_at_most(
            e,
            b.puma_command_timeout_s,
            5.0,
            "mock.base.puma_command_timeout_s",
            "s",
        );
        in_range(e, b.push_period_s, 1.0, "mock.base.push_period_s", "s");
        let a = &self.arm;
        pos_at_most(e, a.tau_s, 10.0, "mock.arm.tau_s", "s");
        pos_at_most(
            e,
            a.max_acceleration,
            1000.0,
            "mock.arm.max_acceleration",
            "rad/s²",
        );
        in_range(e, a.position_gain, 1000.0, "mock.arm.position_gain", "1/s");
        in_range(
            e,
            a.position_noise_rad,
            0.1,
            "mock.arm.position_noise_rad",
            "rad",
        );
        in_range(
            e,
            a.velocity_noise_rad_s,
            1.0,
            "mock.arm.velocity_noise_rad_s",
            "rad/s",
        );
        latency(e, a.latency_s, "mock.arm.latency_s");
        pos_at_most(e, a.state_period_s, 1.0, "mock.arm.state_period_s", "s");
        for (i, q) in a.initial_positions.iter().enumerate() {
            let (lo, hi) = (position_min[i], position_max[i]);
            e.check(
                q.is_finite() && *q >= lo && *q <= hi,
                format!("mock.arm.initial_positions[{i}]"),
                format!(
                    "joint_{} = {q} must be finite and within the arm's position limits (the URDF's) [{lo}, {hi}] rad",
                    i + 1,
                ),
            );
        }
        e.check(
            self.faults.len() <= MAX_MOCK_FAULTS,
            "mock.faults",
            format!("at most {MAX_MOCK_FAULTS} entries"),
        );
        for (i, f) in self.faults.iter().enumerate() {
            e.check(
                f.at_s.is_finite() && f.at_s >= 0.0 && f.at_s <= 1e6,
                format!("mock.faults[{i}].at_s"),
                format!("{} must be in [0, 1e6] s", f.at_s),
            );
        }
    }
}
