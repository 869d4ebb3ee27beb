//! One controller run, the process's main path: load and check the deploy files, build the
//! HAL (the mock robot, or ros2_kortex + the Dingo), supervise the loop (panic hook,
//! signals, watchdog, fault marker), drive it with or without the ROS 2 bridge, report.

use super::cli::{HalKind, RunArgs};
use super::drive::*;
use crate::app::Setup;
use crate::fault_marker::FaultMarker;
use crate::rt::clock::{setup_realtime, MonotonicClock};
use crate::rt::{Controller, LoopReport};
use crate::supervisor;
use rgf_hal::gripper::ConfiguredGripper;
use rgf_hal::mock::gripper::MockGripper;
use rgf_hal::mock::MockRobot;
use rgf_hal::{Clock, Gripper, Robot, SimClock, Time};
use std::process::ExitCode;
use std::time::Duration;

/// Subgoal validity when re-sent from the command line (s).
pub(super) const CLI_SUBGOAL_VALIDITY_S: f64 = 0.5;

/// Runs the controller as `args` say; the process exit code.
// Without ROS 2 the hardware handle is `()`.
#[cfg_attr(not(feature = "ros2"), allow(clippy::unit_arg))]
pub fn run(args: &RunArgs) -> ExitCode {
    let setup = match Setup::load(&args.config) {
        Ok(s) => s,
        Err(errors) => {
            for e in &errors {
                tracing::error!("{e}");
            }
            tracing::error!("refusing to start on an invalid config");
            return ExitCode::from(2);
        }
    };
    if args.sim_time && args.hal != HalKind::Mock {
        tracing::error!("--sim-time needs --hal mock");
        return ExitCode::from(2);
    }
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0 && d <= MAX_DURATION_S) {
            tracing::error!("--duration = {d} must be in (0, {MAX_DURATION_S:e}] s");
            return ExitCode::from(2);
        }
    }
    for n in args.ns.iter().chain(args.peers.iter()) {
        if n.is_empty()
            || !n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            || n.starts_with(|c: char| c.is_ascii_digit())
        {
            tracing::error!("namespace {n:?} must be a ROS 2 name token (letters, digits, _)");
            return ExitCode::from(2);
        }
    }
    let ros = !args.no_ros && cfg!(feature = "ros2");
    if ros && args.sim_time {
        tracing::info!("--sim-time runs without ROS 2 (simulated time has no ROS time)");
    }
    let ros = ros && !args.sim_time;
    if args.hal == HalKind::DingoKinova && !ros {
        tracing::error!(
            "--hal dingo-kinova needs ROS 2 (the arm is driven through ros2_kortex{}); \
             drop --no-ros",
            if cfg!(feature = "ros2") {
                ""
            } else {
                ", and this build has no `ros2` feature"
            }
        );
        return ExitCode::from(2);
    }
    let paused = match supervise(args, &setup) {
        Ok(p) => p,
        Err(e) => {
            tracing::error!("{e}");
            return ExitCode::from(2);
        }
    };
    let robot = match mock_robot(args, &setup) {
        Ok(r) => r,
        Err(e) => {
            tracing::error!("{e}");
            return ExitCode::from(2);
        }
    };
    let mut ctrl = setup.controller();
    ctrl.set_paused(paused);
    let report = match robot {
        Some(robot) => {
            let rig = Rig {
                robot,
                gripper: mock_gripper(&setup),
            };
            if args.sim_time {
                drive(
                    ctrl,
                    rig,
                    SimClock::default(),
                    None,
                    args,
                    &setup,
                    Hw::default(),
                )
            } else {
                let clock = MonotonicClock::new();
                let now = move || clock.now();
                let loop_now: Option<&(dyn Fn() -> Time + Sync)> = ros.then_some(&now);
                drive(ctrl, rig, clock, loop_now, args, &setup, Hw::default())
            }
        }
        None => drive_real(ctrl, args, &setup),
    };
    let code = match report {
        Ok((r, bridge)) => {
            if args.json {
                let out = Output {
                    report: &r.report,
                    ros: bridge.as_ref(),
                    started_paused: paused,
                    paused_subgoals: r.paused_subgoals,
                    inputs_dropped: r.inputs_dropped,
                    finish_error: r.finish_error.as_deref(),
                };
                println!(
                    "{}",
                    serde_json::to_string(&out).expect("report serializes")
                );
            } else {
                print_report(&r.report);
                if paused || r.paused_subgoals > 0 {
                    println!(
                        "started paused: {paused} · subgoals ignored while paused {}",
                        r.paused_subgoals
                    );
                }
                if r.inputs_dropped > 0 {
                    println!(
                        "command-line inputs not queued (queue full): {}",
                        r.inputs_dropped
                    );
                }
                if let Some(b) = &bridge {
                    print_bridge(b);
                }
            }
            if let Some(e) = &r.finish_error {
                tracing::error!("{e}");
            }
            let clean = r.report.stop_reason == "duration" || r.report.stop_reason == "requested";
            if clean && r.finish_error.is_none() {
                ExitCode::SUCCESS
            } else {
                let why = match &r.finish_error {
                    Some(e) if clean => format!("stopping the drivers: {e}"),
                    Some(e) => format!("the loop stopped: {}; then {e}", r.report.stop_reason),
                    None => format!("the loop stopped: {}", r.report.stop_reason),
                };
                supervisor::record_fault(&why);
                ExitCode::FAILURE
            }
        }
        Err(e) => {
            tracing::error!("{e}");
            if !supervisor::panicked() {
                supervisor::record_fault(&e);
            }
            ExitCode::FAILURE
        }
    };
    if supervisor::panicked() {
        ExitCode::from(supervisor::PANIC_EXIT as u8)
    } else {
        code
    }
}

/// The mock robot of `--hal mock`, at `--mock-pose` / `--mock-arm` if given (checked
/// against hal.toml's limits like `[mock.arm] initial_positions`); `None` for real hardware,
/// where those flags are refused.
pub(super) fn mock_robot(args: &RunArgs, setup: &Setup) -> Result<Option<MockRobot>, String> {
    if args.hal != HalKind::Mock {
        if args.mock_pose.is_some() || args.mock_arm.is_some() {
            return Err("--mock-pose and --mock-arm need --hal mock".into());
        }
        return Ok(None);
    }
    let mut hal = setup.hal.clone();
    if let Some(q) = args.mock_arm {
        hal.mock.arm.initial_positions = q;
        let errors: Vec<String> = hal
            .validate("hal.toml")
            .err()
            .into_iter()
            .flatten()
            .filter(|e| {
                e.field()
                    .is_some_and(|f| f.starts_with("mock.arm.initial_positions"))
            })
            .map(|e| e.to_string())
            .collect();
        if !errors.is_empty() {
            return Err(format!("--mock-arm: {}", errors.join("; ")));
        }
    }
    let mut robot = MockRobot::from_config(&hal);
    if let Some(p) = args.mock_pose {
        robot.place_base(p);
    }
    Ok(Some(robot))
}

/// The mock robot's gripper: the simulated one, whatever `gripper.driver` says.
pub(super) fn mock_gripper(setup: &Setup) -> ConfiguredGripper {
    ConfiguredGripper::Mock(Box::new(MockGripper::from_config(&setup.hal)))
}

/// Longest `--duration` (s): 31 years; beyond, time arithmetic would overflow.
pub(super) const MAX_DURATION_S: f64 = 1e9;

/// Installs the supervisor (panic hook, signals, systemd watchdog) and decides whether to
/// start paused: `[supervision] start_paused_after_fault` and the fault marker exists.
pub(super) fn supervise(args: &RunArgs, setup: &Setup) -> Result<bool, String> {
    let sup = &setup.loaded.config.supervision;
    let marker = setup.loaded.fault_marker_path.clone().map(FaultMarker::new);
    let mut paused = false;
    if let Some(m) = &marker {
        if args.resume {
            if m.clear()? {
                tracing::info!(
                    "resumed by the operator (--resume): {} removed",
                    m.path().display()
                );
            }
        } else if let Some(fault) = m.read()? {
            if sup.start_paused_after_fault {
                paused = true;
                tracing::warn!(
                    "PAUSED: the last run ended on a fault ({}: {}); holding, subgoals are \
                     ignored until an operator resumes (--resume, or SIGUSR1)",
                    m.path().display(),
                    fault.trim().replace('\n', "; ")
                );
            }
        }
    }
    supervisor::install(supervisor::Settings {
        fault_marker: marker,
        panic_exit: Duration::from_secs_f64(sup.panic_exit_s),
        stop_grace: Duration::from_secs_f64(sup.stop_grace_s),
    })?;
    let notifier = match crate::sd_notify::Notifier::from_env() {
        Ok(n) => n,
        Err(e) => {
            tracing::warn!("{e}; running without systemd notifications");
            None
        }
    };
    supervisor::spawn(notifier)?;
    Ok(paused)
}

/// A loop report with what the binary adds.
#[derive(Debug)]
pub(super) struct Ran {
    pub(super) report: LoopReport,
    pub(super) paused_subgoals: u64,
    /// The command line's inputs (subgoal, free world) not queued: the loop's input queue
    /// was full.
    pub(super) inputs_dropped: u64,
    /// The drivers' stop after the loop (`deactivate`, `shutdown`) failed: why. The loop's
    /// report still stands (e.g. the bus went off: the loop stopped on it, and the stop
    /// commands could not be sent either).
    pub(super) finish_error: Option<String>,
}

/// Runs the loop (`f`); a panic inside it (fabric, driver) is caught here and the HAL's
/// stop path run: `deactivate` ramps to zero within the acceleration limits and disables.
pub(super) fn guarded<R: Robot, G: Gripper, C: Clock>(
    rig: &mut Rig<R, G>,
    clock: &mut C,
    f: impl FnOnce(&mut Rig<R, G>, &mut C) -> Ran,
) -> Result<Ran, String> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(rig, clock))) {
        Ok(r) => Ok(r),
        Err(_) => {
            let mut stop = match rig.robot.deactivate(clock) {
                Ok(()) => "deactivated (ramped to zero)".to_string(),
                Err(e) => format!("deactivate failed: {e}"),
            };
            if let Err(e) = rig.gripper.deactivate(clock) {
                stop.push_str(&format!("; gripper deactivate failed: {e}"));
            }
            tracing::error!("fault: the loop panicked; drivers {stop}");
            Err(format!("the loop panicked; drivers {stop}"))
        }
    }
}

/// The per-tick hook's supervision part (RT-safe: atomics only): count the tick for the
/// watchdog, apply an operator's resume.
pub(super) fn supervise_tick(c: &mut Controller) {
    supervisor::tick();
    if supervisor::take_resume() {
        c.set_paused(false);
    }
}

#[cfg(feature = "ros2")]
pub(super) type BridgeReport = crate::ros::bridge::BridgeReport;
#[cfg(not(feature = "ros2"))]
pub(super) type BridgeReport = ();
/// The drivers the ROS 2 thread serves besides the bridge's own topics.
#[cfg(feature = "ros2")]
pub(super) type Hw = rgf_ros::hw::Hardware;
#[cfg(not(feature = "ros2"))]
pub(super) type Hw = ();

/// The real robot: KinovaArm (ros2_kortex) plus the base hal.toml names, over the wall
/// clock, with the ROS 2 thread serving the drivers' topics.
#[cfg(feature = "ros2")]
pub(super) fn drive_real(
    ctrl: Controller,
    args: &RunArgs,
    setup: &Setup,
) -> Result<(Ran, Option<BridgeReport>), String> {
    use crate::app::arm_joint_names;
    use rgf_hal::cmd_vel::CmdVelBase;
    use rgf_hal::config::BaseDriver;
    use rgf_hal::dingo::{DingoBase, DingoParams};
    use rgf_hal::kinova::{CommandMode, KinovaArm, KinovaParams};
    use rgf_hal::BaseArm;
    use rgf_ros::hw::{ArmSide, BaseSide, Hardware};
    let hal = &setup.hal;
    let (arm, arm_link) = KinovaArm::new(KinovaParams::from_config(&hal.kinova));
    let arm_side = ArmSide::from_config(arm_link, hal, &arm_joint_names(&setup.model));
    let (gripper, gripper_side) = configured_gripper(hal);
    let clock = MonotonicClock::new();
    let now = move || clock.now();
    if !args.json {
        match &gripper_side {
            Some(g) => println!(
                "gripper: ros2_kortex, action {} (finger joint {})",
                g.action, g.joint
            ),
            None => println!("gripper: simulated (gripper.driver = \"mock\")"),
        }
        println!(
            "arm: ros2_kortex, joint states {} → {:?} {}",
            arm_side.joint_state_topic,
            hal.kinova.command_mode,
            match hal.kinova.command_mode {
                CommandMode::Velocity => &arm_side.velocity_topic,
                CommandMode::Trajectory => &arm_side.trajectory_topic,
            }
        );
    }
    match hal.base.driver {
        BaseDriver::Can => {
            if !args.json {
                println!("base: Dingo over SocketCAN {}", hal.dingo.interface);
            }
            let base =
                DingoBase::socketcan(DingoParams::from_config(&hal.dingo), &hal.dingo.interface);
            let hw = Hardware {
                arm: Some(arm_side),
                base: None,
                gripper: gripper_side,
            };
            let robot = BaseArm::new(base, arm);
            drive(
                ctrl,
                Rig { robot, gripper },
                clock,
                Some(&now),
                args,
                setup,
                hw,
            )
        }
        BaseDriver::CmdVel => {
            let (base, link) = CmdVelBase::new(&hal.dingo);
            let base_side = BaseSide::from_config(link, hal);
            if !args.json {
                println!(
                    "base: Clearpath cmd_vel, twist → {}, odometry ← {}",
                    base_side.cmd_vel_topic, base_side.odom_topic
                );
            }
            let hw = Hardware {
                arm: Some(arm_side),
                base: Some(base_side),
                gripper: gripper_side,
            };
            let robot = BaseArm::new(base, arm);
            drive(
                ctrl,
                Rig { robot, gripper },
                clock,
                Some(&now),
                args,
                setup,
                hw,
            )
        }
    }
}

/// The gripper `gripper.driver` names on the real robot, and the ROS 2 side that serves
/// it (none for the simulated one).
#[cfg(feature = "ros2")]
fn configured_gripper(
    hal: &rgf_hal::config::HalConfig,
) -> (ConfiguredGripper, Option<rgf_ros::gripper::GripperSide>) {
    use rgf_hal::config::GripperDriver;
    use rgf_hal::gripper::{GripperParams, KortexGripper};
    match hal.gripper.driver {
        GripperDriver::Kortex => {
            let (g, link) = KortexGripper::new(GripperParams::from_config(&hal.gripper));
            let side = rgf_ros::gripper::GripperSide::from_config(link, hal);
            (ConfiguredGripper::Kortex(g), Some(side))
        }
        GripperDriver::Mock => (
            ConfiguredGripper::Mock(Box::new(MockGripper::from_config(hal))),
            None,
        ),
    }
}

#[cfg(not(feature = "ros2"))]
pub(super) fn drive_real(
    _: Controller,
    _: &RunArgs,
    _: &Setup,
) -> Result<(Ran, Option<BridgeReport>), String> {
    Err("--hal dingo-kinova needs the `ros2` feature".into())
}

#[derive(serde::Serialize)]
pub(super) struct Output<'a> {
    #[serde(flatten)]
    report: &'a LoopReport,
    #[serde(skip_serializing_if = "Option::is_none")]
    ros: Option<&'a BridgeReport>,
    /// Started paused after a fault.
    started_paused: bool,
    /// Subgoals ignored while paused.
    paused_subgoals: u64,
    /// The command line's inputs not queued (the loop's input queue was full).
    inputs_dropped: u64,
    /// The drivers' stop after the loop failed: why (none: it did not).
    finish_error: Option<&'a str>,
}

#[cfg(feature = "ros2")]
pub(super) fn print_bridge(b: &BridgeReport) {
    if let Some(h) = &b.hardware {
        println!(
            "drivers: joint states {} received, {} handed over, {} refused ({} non-finite, {} missing a joint, {} malformed), {} dropped; {} arm commands published; \
             odometry {} received, {} handed over, {} refused; {} twists published; {} publish errors",
            h.joint_states_received,
            h.joint_states_accepted,
            h.joint_states_rejected_non_finite
                + h.joint_states_rejected_missing_joint
                + h.joint_states_rejected_malformed,
            h.joint_states_rejected_non_finite,
            h.joint_states_rejected_missing_joint,
            h.joint_states_rejected_malformed,
            h.joint_states_dropped,
            h.arm_commands_published,
            h.odometry_received,
            h.odometry_accepted,
            h.odometry_rejected,
            h.twists_published,
            h.publish_errors
        );
    }
    let c = &b.counters;
    println!(
        "ROS 2 /{} (domain {}): subgoals {} received, {} accepted, {} rejected; obstacle sets {}; \
         subgoal latency p50/p99/max {:.0}/{:.0}/{:.0} µs; {} joint states published",
        b.namespace,
        b.domain_id,
        c.subgoals_received,
        c.subgoals_accepted,
        c.rejected(),
        c.obstacle_sets_sent,
        b.subgoal_latency.p50_us,
        b.subgoal_latency.p99_us,
        b.subgoal_latency.max_us,
        b.joint_states_published
    );
}

#[cfg(not(feature = "ros2"))]
pub(super) fn print_bridge(_: &BridgeReport) {}

pub(super) fn print_report(r: &LoopReport) {
    println!("stopped: {}", r.stop_reason);
    println!(
        "ticks {} · overruns {} · period error p50/p99/max {:.0}/{:.0}/{:.0} µs · tick time p50/p99/max {:.0}/{:.0}/{:.0} µs",
        r.ticks,
        r.overruns,
        r.period_err_us_p50,
        r.period_err_us_p99,
        r.period_err_us_max,
        r.step_us_p50,
        r.step_us_p99,
        r.step_us_max
    );
    match r.final_ee_error_m {
        Some(e) => println!(
            "final end-effector error {:.4} m · min clearance {:.3} m",
            e, r.min_clearance_m
        ),
        None => println!("no subgoal given: the robot held still"),
    }
    for s in &r.operator.stops {
        println!(
            "operator stop: {} ({}) at {:.3} s · zero after {} (ramp bound {:.3} s from {:.3}) · {}",
            s.cause,
            s.input,
            s.asserted_at_s,
            s.to_zero_s
                .map(|z| format!("{z:.3} s"))
                .unwrap_or_else(|| "never".into()),
            s.ramp_bound_s,
            s.speed_at_assertion,
            s.resumed_after_s
                .map(|z| format!("resumed after {z:.2} s"))
                .unwrap_or_else(|| "not resumed".into()),
        );
    }
    if r.rejected_inputs + r.step_errors + r.write_errors > 0 {
        println!(
            "rejected inputs {} · fabric step errors {} · HAL write errors {}",
            r.rejected_inputs, r.step_errors, r.write_errors
        );
    }
}

/// Runs the loop; with `ros_clock` (the loop clock, readable from another thread) the ROS 2
/// bridge runs beside it on its own, non-RT thread.
pub(super) fn drive<R: Robot, G: Gripper, C: Clock>(
    ctrl: Controller,
    rig: Rig<R, G>,
    clock: C,
    ros_clock: Option<&(dyn Fn() -> Time + Sync)>,
    args: &RunArgs,
    setup: &Setup,
    hw: Hw,
) -> Result<(Ran, Option<BridgeReport>), String> {
    #[cfg(feature = "ros2")]
    if let Some(loop_now) = ros_clock {
        return drive_ros(ctrl, rig, clock, loop_now, args, setup, hw).map(|(r, b)| (r, Some(b)));
    }
    let _ = (ros_clock, hw);
    drive_local(ctrl, rig, clock, args, setup).map(|r| (r, None))
}

pub(super) fn realtime(args: &RunArgs, setup: &Setup) {
    let cfg = &setup.loaded.config.rt;
    if !args.sim_time && cfg.realtime {
        let rt = setup_realtime(cfg.priority, cfg.lock_memory);
        for w in &rt.warnings {
            tracing::warn!("{w}");
        }
    }
}

/// The hardware the loop drives: the 9-DoF robot and its gripper.
#[derive(Debug)]
pub(super) struct Rig<R, G> {
    pub(super) robot: R,
    pub(super) gripper: G,
}

impl<R: Robot, G: Gripper> Rig<R, G> {
    /// Configures and activates both; a gripper that fails to come up deactivates the
    /// robot again (ramped to zero: it had not moved).
    pub(super) fn start<C: Clock>(&mut self, clock: &mut C) -> Result<(), String> {
        self.robot
            .configure(clock)
            .map_err(|e| format!("configure: {e}"))?;
        self.gripper
            .configure(clock)
            .map_err(|e| format!("gripper configure: {e}"))?;
        self.robot
            .activate(clock)
            .map_err(|e| format!("activate: {e}"))?;
        if let Err(e) = self.gripper.activate(clock) {
            let then = match self.robot.deactivate(clock) {
                Ok(()) => String::new(),
                Err(d) => format!("; then deactivate: {d}"),
            };
            return Err(format!("gripper activate: {e}{then}"));
        }
        Ok(())
    }

    /// Deactivates (the robot ramps to zero first; the hand keeps what it holds) and shuts
    /// both down. Every step is tried; the first error is returned.
    pub(super) fn finish<C: Clock>(&mut self, clock: &mut C) -> Result<(), String> {
        let steps = [
            self.robot
                .deactivate(clock)
                .map_err(|e| format!("deactivate: {e}")),
            self.gripper
                .deactivate(clock)
                .map_err(|e| format!("gripper deactivate: {e}")),
            self.robot
                .shutdown(clock)
                .map_err(|e| format!("shutdown: {e}")),
            self.gripper
                .shutdown(clock)
                .map_err(|e| format!("gripper shutdown: {e}")),
        ];
        steps.into_iter().collect()
    }
}
