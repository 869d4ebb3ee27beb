//! The periodic loop: absolute deadlines, read → tick → write, overrun accounting, and the
//! report. Works with any [`Clock`]: [`super::clock::MonotonicClock`] on the robot, a
//! simulated clock in tests (as fast as the CPU allows).

use super::controller::{Controller, Mode, StopReason};
use super::gripper::GripperStats;
use super::input::Input;
use super::operator::{HaltCause, HaltRecord};
use heapless::spsc::{Consumer, Producer};
use rgf_hal::error::Error as _;
use rgf_hal::{Clock, ErrorKind, Gripper, GripperState, Robot, RobotState, Time, ROBOT_DOF};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// One tick's telemetry for the non-RT side (joint states, diagnostics).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Telemetry {
    /// Tick time.
    pub now: Time,
    /// Measured positions.
    pub q: [f64; ROBOT_DOF],
    /// Measured velocities.
    pub qd: [f64; ROBOT_DOF],
    /// Commanded velocities.
    pub cmd: [f64; ROBOT_DOF],
    /// Tool-frame position (world, m).
    pub ee: [f64; 3],
    /// Smallest clearance over all collision leaves (m).
    pub min_clearance: f64,
    /// Mode.
    pub mode: Mode,
    /// Why halted by an operator input, if halted.
    pub halt: Option<HaltCause>,
    /// The gripper's state this tick (none: its driver failed and the loop is stopping).
    pub gripper: Option<GripperState>,
    /// The last gripper request accepted ([`super::gripper`]).
    pub gripper_seq: Option<u64>,
}

/// The operator inputs' part of the report.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct OperatorReport {
    /// Every operator stop (the first 16): cause, input, time from assertion to a zero
    /// command against the acceleration-limited ramp, resume.
    pub stops: Vec<HaltRecord>,
    /// Stops beyond the recorded ones.
    pub unrecorded_stops: u64,
    /// Resume requests refused (an input still asserted).
    pub resumes_refused: u64,
    /// Subgoals dropped while halted.
    pub halted_subgoals: u64,
    /// Halted at the end, and why.
    pub halted_at_end: Option<HaltCause>,
}

/// What a finished loop reports.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LoopReport {
    /// Ticks run.
    pub ticks: u64,
    /// Ticks that finished after the next deadline (simulated time: whose compute time
    /// exceeded the period).
    pub overruns: u64,
    /// Wake-up lateness p50 (µs).
    pub period_err_us_p50: f64,
    /// Wake-up lateness p99 (µs).
    pub period_err_us_p99: f64,
    /// Wake-up lateness max (µs).
    pub period_err_us_max: f64,
    /// Tick compute time (read + step + write) p50 (µs).
    pub step_us_p50: f64,
    /// Tick compute time p99 (µs).
    pub step_us_p99: f64,
    /// Tick compute time max (µs).
    pub step_us_max: f64,
    /// Tool-to-subgoal distance at the end (m); null without a subgoal.
    pub final_ee_error_m: Option<f64>,
    /// Smallest clearance seen (m).
    pub min_clearance_m: f64,
    /// Why the loop ended.
    pub stop_reason: String,
    /// Inputs rejected.
    pub rejected_inputs: u64,
    /// Ticks held because the subgoal lay inside a box obstacle.
    pub goal_inside_obstacle_ticks: u64,
    /// Ticks held because perception was stale (`[input] obstacles_required`).
    pub perception_stale_ticks: u64,
    /// Obstacle sources dropped for age.
    pub stale_sources: u64,
    /// Obstacles left out for capacity, summed over ticks (the farthest from the robot).
    pub obstacles_dropped: u64,
    /// Ticks whose command the drivers' velocity limits scaled down.
    pub limited_ticks: u64,
    /// Fabric step errors answered with a deceleration.
    pub step_errors: u64,
    /// HAL write errors.
    pub write_errors: u64,
    /// Simulated (true) or wall-clock time.
    pub sim_time: bool,
    /// Operator stops (e-stop, heartbeat, arm fault, pause) and resumes.
    pub operator: OperatorReport,
    /// The gripper's requests and commands.
    pub gripper: GripperStats,
    /// The gripper's last state (none: never read, or its driver failed).
    pub gripper_held_at_end: Option<bool>,
}

/// Options of one loop run.
#[derive(Debug)]
pub struct RunOptions<'a> {
    /// End (controlled stop) at this time, if any.
    pub until: Option<Time>,
    /// Set from another thread (signal) to request a controlled stop.
    pub stop: &'a AtomicBool,
    /// Whether the clock is simulated (for the report).
    pub sim_time: bool,
}

/// What one pass of the loop body did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyOutcome {
    /// The state read, if the read succeeded.
    pub state: Option<RobotState>,
    /// The command written.
    pub command: [f64; ROBOT_DOF],
    /// The HAL's read error, if any (the controller is stopping).
    pub read_error: Option<ErrorKind>,
    /// The HAL's write error, if any (the controller is stopping).
    pub write_error: Option<ErrorKind>,
    /// The gripper's state, or its driver's error (the controller is stopping).
    pub gripper: Result<GripperState, ErrorKind>,
}

/// The loop body, shared by [`run_loop`] and the simulator: the pending inputs in, read
/// the HAL, one controller tick, write the command, then the gripper's request out and its
/// state in ([`Controller::gripper_pass`]). A read or write error, or a gripper fault,
/// starts the controlled stop, exactly as on the robot. Allocation-free.
pub fn loop_body<R: Robot, G: Gripper>(
    ctrl: &mut Controller,
    robot: &mut R,
    gripper: &mut G,
    now: Time,
    inputs: &mut dyn FnMut() -> Option<Input>,
) -> BodyOutcome {
    while let Some(input) = inputs() {
        ctrl.handle(now, input);
    }
    let read = robot.read(now).map_err(|e| e.kind());
    let command = ctrl.tick(now, read.as_ref().map_err(|k| *k));
    let write_error = robot.write(now, &command).err().map(|e| e.kind());
    if let Some(k) = write_error {
        ctrl.begin_stop(StopReason::Hal(k));
    }
    let gripper = ctrl.gripper_pass(gripper, now);
    BodyOutcome {
        state: read.as_ref().ok().copied(),
        command,
        read_error: read.err(),
        write_error,
        gripper,
    }
}

/// Runs the loop until the controller is stopped. The HAL must be active; lifecycle
/// transitions are the caller's. Allocation-free per tick.
#[allow(clippy::too_many_arguments)]
pub fn run_loop<R: Robot, G: Gripper, C: Clock>(
    ctrl: &mut Controller,
    robot: &mut R,
    gripper: &mut G,
    clock: &mut C,
    inputs: &mut Consumer<'_, Input>,
    mut telemetry: Option<&mut Producer<'_, Telemetry>>,
    hook: &mut dyn FnMut(Time, &mut Controller),
    opts: &RunOptions<'_>,
) -> LoopReport {
    let period = Duration::from_secs_f64(ctrl.period_s());
    let mut next = clock.now();
    let mut write_errors = 0u64;
    let mut min_clearance = f64::INFINITY;
    let mut state = RobotState::default();
    while !ctrl.is_stopped() {
        next += period;
        clock.sleep_until(next);
        let wake = clock.now();
        let t0 = Instant::now();
        ctrl.stats
            .period_err
            .record(wake.saturating_since(next).as_secs_f64() * 1e6);
        if opts.stop.load(Ordering::Relaxed) {
            ctrl.begin_stop(StopReason::Requested);
        }
        if let Some(until) = opts.until {
            if wake >= until {
                ctrl.begin_stop(StopReason::Duration);
            }
        }
        hook(wake, ctrl);
        let out = loop_body(ctrl, robot, gripper, wake, &mut || inputs.dequeue());
        if let Some(s) = out.state {
            state = s;
        }
        let cmd = out.command;
        if out.write_error.is_some() {
            write_errors += 1;
        }
        if matches!(ctrl.mode(), Mode::Running | Mode::Holding) {
            min_clearance = min_clearance.min(ctrl.data.report.min_clearance);
        }
        if let Some(tx) = telemetry.as_deref_mut() {
            let ee = ctrl.ee_position();
            let sample = Telemetry {
                now: wake,
                q: state.q,
                qd: state.qd,
                cmd,
                ee: [ee.x, ee.y, ee.z],
                min_clearance: ctrl.data.report.min_clearance,
                mode: ctrl.mode(),
                halt: ctrl.halted(),
                gripper: out.gripper.ok(),
                gripper_seq: ctrl.gripper.last_seq(),
            };
            if tx.enqueue(sample).is_err() {
                ctrl.stats.telemetry_dropped += 1;
            }
        }
        ctrl.stats.ticks += 1;
        let elapsed = if opts.sim_time {
            t0.elapsed()
        } else {
            clock.now().saturating_since(wake)
        };
        ctrl.stats.step.record(elapsed.as_secs_f64() * 1e6);
        if opts.sim_time {
            // Simulated time does not pass while computing: a tick overruns when its
            // compute time alone exceeds the period.
            if elapsed > period {
                ctrl.stats.overruns += 1;
            }
        } else {
            let now = clock.now();
            if now > next + period {
                ctrl.stats.overruns += 1;
                while next + period <= now {
                    next += period;
                }
            }
        }
    }
    let s = &ctrl.stats;
    LoopReport {
        ticks: s.ticks,
        overruns: s.overruns,
        period_err_us_p50: s.period_err.quantile(0.5),
        period_err_us_p99: s.period_err.quantile(0.99),
        period_err_us_max: s.period_err.max(),
        step_us_p50: s.step.quantile(0.5),
        step_us_p99: s.step.quantile(0.99),
        step_us_max: s.step.max(),
        final_ee_error_m: ctrl.ee_error(),
        min_clearance_m: min_clearance,
        stop_reason: ctrl
            .stop_reason()
            .map(|r| r.to_string())
            .unwrap_or_else(|| "none".into()),
        rejected_inputs: s.rejected_inputs,
        goal_inside_obstacle_ticks: s.goal_inside_obstacle_ticks,
        perception_stale_ticks: s.perception_stale_ticks,
        stale_sources: s.stale_sources,
        obstacles_dropped: s.obstacles_dropped,
        limited_ticks: s.limited_ticks,
        step_errors: s.step_errors,
        write_errors,
        sim_time: opts.sim_time,
        operator: OperatorReport {
            stops: ctrl.operator.records().to_vec(),
            unrecorded_stops: ctrl.operator.unrecorded,
            resumes_refused: ctrl.operator.resumes_refused,
            halted_subgoals: ctrl.operator.halted_subgoals,
            halted_at_end: ctrl.halted(),
        },
        gripper: ctrl.gripper.stats,
        gripper_held_at_end: ctrl.gripper.state().map(|g| g.held),
    }
}
