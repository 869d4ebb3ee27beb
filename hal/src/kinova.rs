//! The Kinova Gen3 Lite through Kinova's ROS 2 driver (ros2_kortex), `puma-can.md` §3.
//!
//! The ROS 2 I/O runs on the controller's non-RT ROS 2 thread (`rgf_ros::hw`,
//! topics from hal.toml `[kinova]`); this driver is the RT side, and the two exchange data through lock-free SPSC queues
//! ([`KinovaLink`] is the non-RT end):
//!
//! * in: `/joint_states` → [`JointStateMsg`] (the non-RT side stamps them with the shared
//!   clock when received);
//! * out: [`ArmCommandMsg::Trajectory`], a short position trajectory for
//!   `/joint_trajectory_controller/joint_trajectory` (joint_1..joint_6; positions required,
//!   velocities given), or [`ArmCommandMsg::Velocity`] for a joint-velocity controller where
//!   the driver offers one (`command_mode = "velocity"`).
//!
//! The driver keeps a reference (`q_ref`, `qd_out`) that ramps, at each joint's acceleration
//! limit, toward the velocity last commanded ([`crate::ramp::ramp`]). Each `write` first
//! moves it over the period just ended toward the *previous* command (the motion the last
//! trajectory described), then sends the trajectory of the ramp from there toward the new
//! one at `trajectory_points` times over `trajectory_horizon_s` ([`ramp_trajectory`]). So
//! each trajectory continues the one before in position and velocity: a braking reference
//! makes the JTC's desired position slow down, never step back (a constant-velocity
//! trajectory, replaced by a slower one a period later, made the simulated arm pass its
//! final position by up to 2.7 v·τ and return). This is also the reference the
//! controller's braking governor models.
//! If commands stop, the JTC holds the last point after the
//! horizon; the driver does not rely on that alone (the kortex driver clamps nothing and its
//! twist path has no timeout), so it:
//!
//! * checks every command against the velocity limits (non-finite or beyond → OutOfRange),
//!   slews it within the acceleration limits and keeps `q_ref` inside the position limits and
//!   within `max_tracking_error_rad` of the measured position;
//! * on a stale command (no `write` for `command_timeout_s`) or stale state (no joint state for
//!   `state_timeout_s`, latched as a Timeout) sends a decelerating stop trajectory
//!   ([`stop_trajectory`]) by itself.
//!
//! Why over 600 lines: its unit tests; the driver itself is about 550 lines.

use core::time::Duration;

use crate::config::KinovaConfig;
use crate::error::{Error, ErrorKind};
use crate::spsc::{self, Rx, Tx};
use crate::time::{Clock, Time};
use crate::traits::{
    Arm, ArmCommand, ArmState, ErrorType, Lifecycle, LifecycleState, StateError, Transition,
    ARM_DOF,
};

/// Largest number of points in one trajectory.
pub const MAX_POINTS: usize = 8;
/// Capacity of the joint-state queue (non-RT → RT).
pub const STATE_QUEUE: usize = 32;
/// Capacity of the command queue (RT → non-RT).
pub const COMMAND_QUEUE: usize = 16;

/// One trajectory point (`trajectory_msgs/JointTrajectoryPoint`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrajectoryPoint {
    /// Joint positions, rad.
    pub positions: [f64; ARM_DOF],
    /// Joint velocities, rad/s.
    pub velocities: [f64; ARM_DOF],
    /// Time from the trajectory's start.
    pub time_from_start: Duration,
}

/// A short joint trajectory (joint_1..joint_6, all six always given).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory {
    /// Time the trajectory was generated (the shared clock).
    pub stamp: Time,
    /// Points, in increasing `time_from_start`.
    pub points: heapless::Vec<TrajectoryPoint, MAX_POINTS>,
}

/// What the RT side sends to the ROS 2 thread.
#[derive(Debug, Clone, PartialEq)]
pub enum ArmCommandMsg {
    /// Publish on `/joint_trajectory_controller/joint_trajectory`.
    Trajectory(Trajectory),
    /// Publish to a joint-velocity controller (rad/s).
    Velocity {
        /// generation time
        stamp: Time,
        /// joint velocities, rad/s
        velocities: [f64; ARM_DOF],
    },
}

/// A `/joint_states` sample for joint_1..joint_6.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointStateMsg {
    /// Receive time (the shared clock).
    pub stamp: Time,
    /// Positions, rad.
    pub positions: [f64; ARM_DOF],
    /// Velocities, rad/s.
    pub velocities: [f64; ARM_DOF],
}

/// The non-RT end of the arm driver's queues.
#[derive(Debug)]
pub struct KinovaLink {
    states: Tx<JointStateMsg>,
    commands: Rx<ArmCommandMsg>,
    /// Joint states the RT side had no room for.
    pub states_dropped: u64,
}

impl KinovaLink {
    /// Hand a joint state to the RT side (dropped and counted if its queue is full).
    pub fn push_joint_state(&mut self, s: JointStateMsg) -> bool {
        let ok = self.states.enqueue(s).is_ok();
        if !ok {
            self.states_dropped += 1;
        }
        ok
    }
    /// The next command to publish.
    pub fn pop_command(&mut self) -> Option<ArmCommandMsg> {
        self.commands.dequeue()
    }
}

/// Errors of the Kinova driver.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum KinovaError {
    /// Wrong lifecycle state.
    #[error(transparent)]
    State(#[from] StateError),
    /// No joint state at activation.
    #[error("no /joint_states within {0:?} of activation")]
    NoState(Duration),
    /// Joint states stopped arriving.
    #[error("/joint_states stale for {age_ms} ms")]
    StateTimeout {
        /// age of the newest state, ms
        age_ms: u64,
    },
    /// A command was non-finite or beyond the velocity limit.
    #[error("joint_{joint} velocity {value} outside ±{limit}")]
    OutOfRange {
        /// 1-based joint number
        joint: usize,
        /// commanded value
        value: f64,
        /// limit
        limit: f64,
    },
}

impl Error for KinovaError {
    fn kind(&self) -> ErrorKind {
        match self {
            KinovaError::State(e) => e.kind(),
            KinovaError::NoState(_) | KinovaError::StateTimeout { .. } => ErrorKind::Timeout,
            KinovaError::OutOfRange { .. } => ErrorKind::OutOfRange,
        }
    }
}

/// How commands leave the driver (`kinova.command_mode`: `"trajectory"` or `"velocity"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandMode {
    /// Position trajectories for joint_trajectory_controller.
    Trajectory,
    /// Joint velocities for a joint-velocity controller.
    Velocity,
}

/// Driver parameters (from [`KinovaConfig`]).
#[derive(Debug, Clone, PartialEq)]
pub struct KinovaParams {
    /// Output mode.
    pub mode: CommandMode,
    /// Velocity limits, rad/s.
    pub max_velocity: [f64; ARM_DOF],
    /// Acceleration limits, rad/s².
    pub max_acceleration: [f64; ARM_DOF],
    /// Lower position limits, rad.
    pub position_min: [f64; ARM_DOF],
    /// Upper position limits, rad.
    pub position_max: [f64; ARM_DOF],
    /// Trajectory length.
    pub horizon: Duration,
    /// Points per trajectory.
    pub points: usize,
    /// Largest |q_ref − q_measured|, rad.
    pub max_tracking_error: f64,
    /// Command watchdog.
    pub command_timeout: Duration,
    /// State watchdog.
    pub state_timeout: Duration,
    /// Wait for a first state at activation.
    pub activate_timeout: Duration,
}

impl KinovaParams {
    /// Whether joint `j` at `q` moving at `v` is at a position limit and moving into it.
    #[inline]
    fn pushes_limit(&self, j: usize, q: f64, v: f64) -> bool {
        q <= self.position_min[j] && v < 0.0 || q >= self.position_max[j] && v > 0.0
    }

    /// From the validated configuration (whose acceleration and position limits came from
    /// the robot model, see [`crate::config::ModelLimits`]).
    pub fn from_config(c: &KinovaConfig) -> Self {
        KinovaParams {
            mode: c.command_mode,
            max_velocity: c.max_velocity,
            max_acceleration: c.max_acceleration,
            position_min: c.position_min,
            position_max: c.position_max,
            horizon: Duration::from_secs_f64(c.trajectory_horizon_s),
            points: c.trajectory_points.clamp(1, MAX_POINTS),
            max_tracking_error: c.max_tracking_error_rad,
            command_timeout: Duration::from_secs_f64(c.command_timeout_s),
            state_timeout: Duration::from_secs_f64(c.state_timeout_s),
            activate_timeout: Duration::from_secs_f64(c.activate_timeout_s),
        }
    }
}

/// One joint `t` s along the ramp from (`q0`, `v0`) toward `target` at `a`, its position
/// clamped to [`lo`, `hi`]: (position, velocity), the velocity 0 where the clamp held it.
/// One point of [`ramp_trajectory`], and where the driver's own stop finds the JTC.
#[inline]
fn ramp_point(q0: f64, v0: f64, target: f64, a: f64, t: f64, lo: f64, hi: f64) -> (f64, f64) {
    let (d, v) = crate::ramp::ramp(v0, target, a, t);
    let x = q0 + d;
    let c = x.clamp(lo, hi);
    (c, if c != x { 0.0 } else { v })
}

/// The ramp from (q0, qd) toward the velocity `target` at each joint's `amax`
/// ([`crate::ramp::ramp`]) as `n` points over `horizon`: point i (1..=n) at t_i = horizon·i/n,
/// positions clamped to [pmin, pmax] (a joint that reaches a limit gets velocity 0 there).
#[allow(clippy::too_many_arguments)]
pub fn ramp_trajectory(
    stamp: Time,
    q0: &[f64; ARM_DOF],
    qd: &[f64; ARM_DOF],
    target: &[f64; ARM_DOF],
    amax: &[f64; ARM_DOF],
    horizon: Duration,
    n: usize,
    limits: (&[f64; ARM_DOF], &[f64; ARM_DOF]),
) -> Trajectory {
    let n = n.clamp(1, MAX_POINTS);
    let (pmin, pmax) = limits;
    let mut traj = Trajectory {
        stamp,
        points: heapless::Vec::new(),
    };
    for i in 1..=n {
        let t = horizon.mul_f64(i as f64 / n as f64);
        let ts = t.as_secs_f64();
        let mut p = TrajectoryPoint {
            time_from_start: t,
            ..Default::default()
        };
        for j in 0..ARM_DOF {
            (p.positions[j], p.velocities[j]) =
                ramp_point(q0[j], qd[j], target[j], amax[j], ts, pmin[j], pmax[j]);
        }
        // n ≤ MAX_POINTS, the capacity: cannot fail.
        let _ = traj.points.push(p);
    }
    traj
}

/// A stop trajectory from (q0, qd) decelerating every joint at its own `amax` to rest:
/// q(t) = q0 + qd·t − ½·sgn(qd)·a·t² until t_j = |qd|/a, then held. `n` points spread over the
/// longest stop time (at least 20 ms, so a resting arm gets a hold point).
pub fn stop_trajectory(
    stamp: Time,
    q0: &[f64; ARM_DOF],
    qd: &[f64; ARM_DOF],
    amax: &[f64; ARM_DOF],
    n: usize,
) -> Trajectory {
    let n = n.clamp(1, MAX_POINTS);
    let t_stop: [f64; ARM_DOF] = core::array::from_fn(|j| qd[j].abs() / amax[j]);
    let total = t_stop.iter().copied().fold(0.02, f64::max);
    let mut traj = Trajectory {
        stamp,
        points: heapless::Vec::new(),
    };
    for i in 1..=n {
        let t = total * i as f64 / n as f64;
        let mut p = TrajectoryPoint {
            time_from_start: Duration::from_secs_f64(t),
            ..Default::default()
        };
        for j in 0..ARM_DOF {
            let a = amax[j] * qd[j].signum();
            let tj = t.min(t_stop[j]);
            p.positions[j] = q0[j] + qd[j] * tj - 0.5 * a * tj * tj;
            p.velocities[j] = if t < t_stop[j] { qd[j] - a * t } else { 0.0 };
        }
        let _ = traj.points.push(p);
    }
    traj
}

/// Counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct KinovaStats {
    /// Joint states received.
    pub states_rx: u64,
    /// Commands sent.
    pub commands_tx: u64,
    /// Commands the queue had no room for (the ROS 2 thread is behind).
    pub commands_dropped: u64,
    /// Stop trajectories the driver sent by itself.
    pub self_stops: u64,
}

/// The Gen3 Lite driver (RT side).
#[derive(Debug)]
pub struct KinovaArm {
    params: KinovaParams,
    states: Rx<JointStateMsg>,
    commands: Tx<ArmCommandMsg>,
    state: LifecycleState,
    last: Option<JointStateMsg>,
    q_ref: [f64; ARM_DOF],
    qd_out: [f64; ARM_DOF],
    /// The velocity the reference ramps toward: the last command, after the limits.
    target: [f64; ARM_DOF],
    last_write: Time,
    stale: bool,
    latched: Option<KinovaError>,
    stats: KinovaStats,
}

impl KinovaArm {
    /// The driver and the non-RT end of its queues (allocated here, once).
    pub fn new(params: KinovaParams) -> (Self, KinovaLink) {
        let (sp, sc) = spsc::channel::<JointStateMsg, STATE_QUEUE>();
        let (cp, cc) = spsc::channel::<ArmCommandMsg, COMMAND_QUEUE>();
        let arm = KinovaArm {
            params,
            states: sc,
            commands: cp,
            state: LifecycleState::Unconfigured,
            last: None,
            q_ref: [0.0; ARM_DOF],
            qd_out: [0.0; ARM_DOF],
            target: [0.0; ARM_DOF],
            last_write: Time::ZERO,
            stale: false,
            latched: None,
            stats: KinovaStats::default(),
        };
        (
            arm,
            KinovaLink {
                states: sp,
                commands: cc,
                states_dropped: 0,
            },
        )
    }

    /// Parameters.
    pub fn params(&self) -> &KinovaParams {
        &self.params
    }
    /// Counters.
    pub fn stats(&self) -> KinovaStats {
        self.stats
    }
    /// The integrated position reference.
    pub fn reference(&self) -> [f64; ARM_DOF] {
        self.q_ref
    }
    /// The reference velocity at the last write (it ramps toward [`Self::target_velocity`]).
    pub fn output_velocity(&self) -> [f64; ARM_DOF] {
        self.qd_out
    }
    /// The velocity the reference ramps toward: the last command, after the limits.
    pub fn target_velocity(&self) -> [f64; ARM_DOF] {
        self.target
    }
    /// The latched fault.
    pub fn latched_fault(&self) -> Option<KinovaError> {
        self.latched
    }

    fn drain(&mut self) {
        while let Some(s) = self.states.dequeue() {
            self.stats.states_rx += 1;
            self.last = Some(s);
        }
    }

    fn push(&mut self, m: ArmCommandMsg) {
        if self.commands.enqueue(m).is_ok() {
            self.stats.commands_tx += 1;
        } else {
            self.stats.commands_dropped += 1;
        }
    }

    fn self_stop(&mut self, now: Time) {
        // Start where the JTC is: on the last trajectory sent, followed since the last
        // write, or held at its last point once its horizon has passed.
        let p = &self.params;
        let since = now.saturating_since(self.last_write);
        let t = since.min(p.horizon).as_secs_f64();
        for j in 0..ARM_DOF {
            let (q, v) = ramp_point(
                self.q_ref[j],
                self.qd_out[j],
                self.target[j],
                p.max_acceleration[j],
                t,
                p.position_min[j],
                p.position_max[j],
            );
            self.q_ref[j] = q;
            self.qd_out[j] = if since >= p.horizon { 0.0 } else { v };
        }
        let q0 = self.q_ref;
        let qd = self.qd_out;
        let m = match self.params.mode {
            CommandMode::Trajectory => {
                let t = stop_trajectory(
                    now,
                    &q0,
                    &qd,
                    &self.params.max_acceleration,
                    self.params.points,
                );
                if let Some(last) = t.points.last() {
                    self.q_ref = last.positions;
                }
                ArmCommandMsg::Trajectory(t)
            }
            CommandMode::Velocity => ArmCommandMsg::Velocity {
                stamp: now,
                velocities: [0.0; ARM_DOF],
            },
        };
        self.qd_out = [0.0; ARM_DOF];
        self.target = [0.0; ARM_DOF];
        self.stats.self_stops += 1;
        self.push(m);
    }

    fn make_state(&self) -> ArmState {
        let s = self.last.unwrap_or_default();
        ArmState {
            positions: s.positions,
            velocities: s.velocities,
            stamp: s.stamp,
        }
    }
}

impl ErrorType for KinovaArm {
    type Error = KinovaError;
}

impl Lifecycle for KinovaArm {
    fn lifecycle_state(&self) -> LifecycleState {
        self.state
    }
    fn configure(&mut self, _clock: &mut dyn Clock) -> Result<(), KinovaError> {
        self.state = self.state.check(Transition::Configure)?;
        Ok(())
    }
    fn activate(&mut self, clock: &mut dyn Clock) -> Result<(), KinovaError> {
        let next = self.state.check(Transition::Activate)?;
        let deadline = clock.now() + self.params.activate_timeout;
        loop {
            self.drain();
            if self.last.is_some() {
                break;
            }
            if clock.now() >= deadline {
                return Err(KinovaError::NoState(self.params.activate_timeout));
            }
            clock.sleep(Duration::from_millis(5));
        }
        let now = clock.now();
        let s = self.last.unwrap_or_default();
        self.q_ref = s.positions;
        self.qd_out = [0.0; ARM_DOF];
        self.last_write = now;
        self.stale = false;
        self.latched = None;
        // Start from a hold at the measured position.
        self.self_stop(now);
        self.stats.self_stops -= 1;
        self.state = next;
        Ok(())
    }
    fn deactivate(&mut self, clock: &mut dyn Clock) -> Result<(), KinovaError> {
        let next = self.state.check(Transition::Deactivate)?;
        // The stop trajectory decelerates within the limits; the JTC executes it.
        self.self_stop(clock.now());
        self.latched = None;
        self.state = next;
        Ok(())
    }
    fn shutdown(&mut self, clock: &mut dyn Clock) -> Result<(), KinovaError> {
        let next = self.state.check(Transition::Shutdown)?;
        if self.state == LifecycleState::Active {
            self.self_stop(clock.now());
        }
        self.state = next;
        Ok(())
    }
}

impl Arm for KinovaArm {
    fn read(&mut self, now: Time) -> Result<ArmState, KinovaError> {
        self.state.check_active()?;
        self.drain();
        let stamp = self.last.map(|s| s.stamp).unwrap_or(Time::ZERO);
        let age = now.saturating_since(stamp);
        if age > self.params.state_timeout && self.latched.is_none() {
            self.latched = Some(KinovaError::StateTimeout {
                age_ms: age.as_millis() as u64,
            });
            self.self_stop(now);
        }
        let stale = now.saturating_since(self.last_write) > self.params.command_timeout;
        if stale && !self.stale {
            self.self_stop(now);
        }
        self.stale = stale;
        match self.latched {
            Some(e) => Err(e),
            None => Ok(self.make_state()),
        }
    }

    fn write(&mut self, now: Time, cmd: &ArmCommand) -> Result<(), KinovaError> {
        self.state.check_active()?;
        let p = &self.params;
        let mut bad = None;
        for j in 0..ARM_DOF {
            if !cmd[j].is_finite() || cmd[j].abs() > p.max_velocity[j] * 1.01 + 1e-9 {
                bad = Some(KinovaError::OutOfRange {
                    joint: j + 1,
                    value: cmd[j],
                    limit: p.max_velocity[j],
                });
                break;
            }
        }
        let dt = now.secs_since(self.last_write).min(0.1);
        self.last_write = now;
        self.stale = false;
        if self.latched.is_some() {
            // Stop already sent; keep the arm where the stop trajectory ends.
            return Err(self
                .latched
                .unwrap_or(KinovaError::StateTimeout { age_ms: 0 }));
        }
        let measured = self.last.map(|s| s.positions).unwrap_or(self.q_ref);
        // The period just ended: the reference ramped toward the previous command, as the
        // trajectory sent then described.
        for j in 0..ARM_DOF {
            let (d, mut v) =
                crate::ramp::ramp(self.qd_out[j], self.target[j], p.max_acceleration[j], dt);
            let q = (self.q_ref[j] + d).clamp(
                measured[j] - p.max_tracking_error,
                measured[j] + p.max_tracking_error,
            );
            if p.pushes_limit(j, q, v) {
                v = 0.0;
            }
            self.q_ref[j] = q.clamp(p.position_min[j], p.position_max[j]);
            self.qd_out[j] = v;
            self.target[j] = if bad.is_some() {
                0.0
            } else {
                cmd[j].clamp(-p.max_velocity[j], p.max_velocity[j])
            };
        }
        let m = match p.mode {
            CommandMode::Trajectory => ArmCommandMsg::Trajectory(ramp_trajectory(
                now,
                &self.q_ref,
                &self.qd_out,
                &self.target,
                &p.max_acceleration,
                p.horizon,
                p.points,
                (&p.position_min, &p.position_max),
            )),
            // A velocity controller holds what it is given: the reference one period on.
            CommandMode::Velocity => ArmCommandMsg::Velocity {
                stamp: now,
                velocities: core::array::from_fn(|j| {
                    let a = p.max_acceleration[j];
                    let v = crate::ramp::ramp(self.qd_out[j], self.target[j], a, dt).1;
                    if p.pushes_limit(j, self.q_ref[j], v) {
                        0.0
                    } else {
                        v
                    }
                }),
            },
        };
        self.push(m);
        bad.map_or(Ok(()), Err)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: [f64; 6] = [-2.0; 6];
    const MAX: [f64; 6] = [2.0; 6];

    const AMAX: [f64; 6] = [0.86, 0.43, 0.34, 0.86, 8.6, 8.6];

    fn ramp_traj(q0: &[f64; 6], qd: &[f64; 6], target: &[f64; 6], ms: u64, n: usize) -> Trajectory {
        let h = Duration::from_millis(ms);
        ramp_trajectory(Time::ZERO, q0, qd, target, &AMAX, h, n, (&MIN, &MAX))
    }

    #[test]
    fn trajectory_at_the_commanded_velocity_is_its_integral() {
        let q0 = [0.1, -0.2, 0.3, 0.0, 1.0, -1.0];
        let qd = [0.5, -0.5, 0.0, 0.25, 0.1, -0.3];
        let t = ramp_traj(&q0, &qd, &qd, 120, 3);
        assert_eq!(t.points.len(), 3);
        for (i, p) in t.points.iter().enumerate() {
            let ts = 0.04 * (i + 1) as f64;
            assert!((p.time_from_start.as_secs_f64() - ts).abs() < 1e-12);
            for j in 0..6 {
                assert!((p.positions[j] - (q0[j] + qd[j] * ts)).abs() < 1e-12);
                assert_eq!(p.velocities[j], qd[j]);
            }
        }
    }

    #[test]
    fn trajectory_ramps_toward_the_command_at_the_acceleration_limit() {
        let q0 = [0.0; 6];
        let qd = [0.2, -0.1, 0.0, 0.0, 0.3, 0.0];
        let target = [0.0, 0.1, 0.2, 0.0, -0.3, 0.0];
        let t = ramp_traj(&q0, &qd, &target, 120, 6);
        let mut prev = (0.0, qd, q0);
        for p in &t.points {
            let ts = p.time_from_start.as_secs_f64();
            let h = ts - prev.0;
            for j in 0..6 {
                let dv = p.velocities[j] - prev.1[j];
                assert!(dv.abs() <= AMAX[j] * h + 1e-12, "joint {j}: {dv} in {h} s");
                // Independent: a linear velocity between points moves by its mean (the ramp
                // reaching its target inside an interval moves less than the bound below).
                let dq = p.positions[j] - prev.2[j];
                let lo = prev.1[j].min(p.velocities[j]) * h - 1e-12;
                let hi = prev.1[j].max(p.velocities[j]) * h + 1e-12;
                assert!(dq >= lo && dq <= hi, "joint {j}: {dq} not in [{lo}, {hi}]");
            }
            prev = (ts, p.velocities, p.positions);
        }
        // Joint 5 reverses at 8.6 rad/s² and holds -0.3 from 0.07 s on.
        assert_eq!(t.points.last().unwrap().velocities[4], -0.3);
        assert_eq!(t.points.last().unwrap().velocities[3], 0.0);
    }

    #[test]
    fn trajectory_respects_position_limits() {
        let q0 = [1.99, 0.0, 0.0, 0.0, 0.0, -1.99];
        let qd = [0.5, 0.0, 0.0, 0.0, 0.0, -0.5];
        let t = ramp_traj(&q0, &qd, &qd, 100, 4);
        for p in &t.points {
            assert!(p.positions[0] <= 2.0 && p.positions[5] >= -2.0);
        }
        let last = t.points.last().unwrap();
        assert_eq!((last.positions[0], last.velocities[0]), (2.0, 0.0));
        assert_eq!((last.positions[5], last.velocities[5]), (-2.0, 0.0));
    }

    #[test]
    fn stop_trajectory_decelerates_within_limits() {
        let q0 = [0.0; 6];
        let qd = [0.5, -0.4, 0.0, 0.1, 0.3, -0.3];
        let a = [1.0, 0.5, 0.4, 1.0, 10.0, 10.0];
        let t = stop_trajectory(Time::ZERO, &q0, &qd, &a, 8);
        let last = t.points.last().unwrap();
        assert!((last.time_from_start.as_secs_f64() - 0.8).abs() < 1e-9); // joint 2: 0.4/0.5
        for j in 0..6 {
            assert_eq!(last.velocities[j], 0.0);
            // Independent: stopping distance v²/(2a).
            let dist = qd[j] * qd[j] / (2.0 * a[j]) * qd[j].signum();
            assert!((last.positions[j] - dist).abs() < 1e-9, "joint {j}");
        }
        // Velocity between consecutive points never changes faster than the limit.
        let mut prev = (0.0, qd);
        for p in &t.points {
            let ts = p.time_from_start.as_secs_f64();
            for j in 0..6 {
                assert!((p.velocities[j] - prev.1[j]).abs() <= a[j] * (ts - prev.0) + 1e-9);
            }
            prev = (ts, p.velocities);
        }
    }
}
