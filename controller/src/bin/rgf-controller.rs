//! `rgf-controller`: the robot-side process. Runs the fabrics controller's real-time loop
//! over a HAL (the mock robot, or the Dingo over SocketCAN + the Kinova arm), and checks
//! deploy configs.
//!
//! ```text
//! rgf-controller --config deploy/dinova/controller.toml --hal mock --subgoal 1.0,0.4,0.6 --duration 10
//! rgf-controller --config deploy/dinova/controller.toml --hal mock --subgoal 1.0,0.4,0.6 --duration 10 --sim-time --json
//! rgf-controller check-config deploy/dinova/controller.toml
//! rgf-controller --config deploy/dinova/controller.toml --ns robot2 --peer robot1   # subgoals over ROS 2
//! rgf-controller --config deploy/dinova/controller.toml --hal dingo-kinova          # the real robot
//! ```
//!
//! With ROS 2 (the default unless `--no-ros` or `--sim-time`), a bridge thread subscribes
//! `/<ns>/subgoal` and `/<ns>/obstacles` (and `/<peer>/collision_spheres`), validates them
//! and feeds the RT loop through its lock-free queue, and publishes the loop's telemetry as
//! `/<ns>/joint_states`, `/<ns>/ee_pose`, `/<ns>/collision_spheres` and `/<ns>/diagnostics`.
//! `ROS_DOMAIN_ID` overrides `[ros] domain_id`. The RT thread never touches DDS.
//!
//! `--hal dingo-kinova` (needs ROS 2): the arm is ros2_kortex's (joint states in, trajectories
//! or velocities out, on hal.toml's `[kinova]` topics) and the base is the Dingo over
//! SocketCAN (`[base] driver = "can"`) or Clearpath's stack (`"cmd_vel"`: Twist out,
//! Odometry in); the same bridge thread serves those topics through the drivers' lock-free
//! queues ([`rgf_controller::ros::hw`]).
//!
//! Why over 600 lines: the binary still holds the application's wiring (threads, signals, the ROS 2
//! bridge, reports); moving it into an `app` module is planned (issue #16, crates by concern).

use clap::{Parser, Subcommand, ValueEnum};
use heapless::spsc::Queue;
use rgf_controller::app::Setup;
use rgf_controller::fault_marker::FaultMarker;
use rgf_controller::rt::clock::{setup_realtime, MonotonicClock};
use rgf_controller::rt::{
    run_loop, Controller, Input, LoopReport, ObstacleSet, RunOptions, Source, Subgoal, Telemetry,
};
use rgf_controller::supervisor;
use rgf_hal::mock::MockRobot;
use rgf_hal::{Clock, Robot, SimClock, Time};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(
    name = "rgf-controller",
    about = "RGF whole-body fabrics controller (robot side)",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    cmd: Option<Cmd>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Load and validate a controller config and everything it names; print a summary or
    /// every error with its file and field. Exit 0 only when valid.
    CheckConfig {
        /// The controller config (controller.toml).
        file: PathBuf,
    },
    /// For systemd's `ExecStopPost=`: when the service ended on a fault that the process
    /// could not record itself (a watchdog kill, SIGKILL, a crash), record it in the fault
    /// marker, so the restarted controller starts paused. Reads `$SERVICE_RESULT`,
    /// `$EXIT_CODE` and `$EXIT_STATUS`; exit status 2 (invalid config) is not a fault.
    RecordFault {
        /// The controller config (controller.toml) naming `[supervision] fault_marker`.
        file: PathBuf,
    },
}

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
enum HalKind {
    /// The simulated Dingo + Gen3 Lite (real drivers over simulated devices).
    Mock,
    /// The real robot: Gen3 Lite through ros2_kortex, Dingo over SocketCAN or Clearpath's
    /// cmd_vel (hal.toml `[base] driver`). Needs ROS 2.
    DingoKinova,
}

#[derive(clap::Args, Debug)]
struct RunArgs {
    /// The controller config.
    #[arg(long, default_value = "deploy/dinova/controller.toml")]
    config: PathBuf,
    /// Which hardware to drive.
    #[arg(long, value_enum, default_value = "mock")]
    hal: HalKind,
    /// A fixed end-effector subgoal X,Y,Z (world frame, m), re-sent at 10 Hz like a planner.
    #[arg(long, value_parser = parse_xyz, allow_hyphen_values = true)]
    subgoal: Option<[f64; 3]>,
    /// Run for this long (s, at most 1e9), then stop in a controlled way.
    #[arg(long)]
    duration: Option<f64>,
    /// Resume after a fault: remove the fault marker (`[supervision] fault_marker`) and
    /// start unpaused. A running paused controller resumes on SIGUSR1.
    #[arg(long)]
    resume: bool,
    /// Run on simulated time as fast as possible (mock HAL only).
    #[arg(long)]
    sim_time: bool,
    /// Print one JSON object with the loop statistics at the end.
    #[arg(long)]
    json: bool,
    /// Without ROS 2 (e.g. under qemu user-mode emulation, which lacks IP_MULTICAST_IF).
    #[arg(long)]
    no_ros: bool,
    /// ROS 2 namespace of this robot (overrides `[ros] namespace`).
    #[arg(long)]
    ns: Option<String>,
    /// Another robot's namespace whose collision spheres are obstacles here (repeatable).
    #[arg(long = "peer")]
    peers: Vec<String>,
    /// Mock HAL only: the simulated base starts at X,Y,YAW (world frame, m and rad) instead
    /// of the origin (a scene's start pose; the DDS experiments place each robot so).
    #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
    mock_pose: Option<[f64; 3]>,
    /// Mock HAL only: the simulated arm starts at these six joint positions (rad), instead
    /// of hal.toml's `[mock.arm] initial_positions`; checked against the same limits.
    #[arg(long, value_parser = parse_arm, allow_hyphen_values = true)]
    mock_arm: Option<[f64; 6]>,
}

fn parse_numbers<const N: usize>(s: &str, what: &str) -> Result<[f64; N], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<Result<_, _>>()?;
    match <[f64; N]>::try_from(v.as_slice()) {
        Ok(a) if a.iter().all(|x| x.is_finite()) => Ok(a),
        _ => Err(format!("expected {N} finite numbers {what}")),
    }
}

fn parse_pose(s: &str) -> Result<[f64; 3], String> {
    let p = parse_numbers::<3>(s, "X,Y,YAW")?;
    if p[0].abs() > MAX_MOCK_POSE_M || p[1].abs() > MAX_MOCK_POSE_M {
        return Err(format!(
            "X,Y must be within ±{MAX_MOCK_POSE_M} m of the origin"
        ));
    }
    Ok(p)
}

fn parse_arm(s: &str) -> Result<[f64; 6], String> {
    parse_numbers::<6>(s, "Q1,...,Q6 (rad)")
}

/// Farthest `--mock-pose` from the origin (m): a floor plan, not a map.
const MAX_MOCK_POSE_M: f64 = 100.0;

fn parse_xyz(s: &str) -> Result<[f64; 3], String> {
    parse_numbers::<3>(s, "X,Y,Z")
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    rgf_controller::logging::init();
    match cli.cmd {
        Some(Cmd::CheckConfig { file }) => check_config(&file),
        Some(Cmd::RecordFault { file }) => record_fault_after_exit(&file),
        None => run(&cli.run),
    }
}

fn check_config(file: &std::path::Path) -> ExitCode {
    match Setup::load(file) {
        Ok(s) => {
            println!("{}: valid", file.display());
            println!("{}", s.summary());
            ExitCode::SUCCESS
        }
        Err(errors) => {
            for e in &errors {
                eprintln!("error: {e}");
            }
            eprintln!(
                "{}: {} error(s); the controller will not start",
                file.display(),
                errors.len()
            );
            ExitCode::from(2)
        }
    }
}

fn record_fault_after_exit(file: &std::path::Path) -> ExitCode {
    let loaded = match rgf_controller::rt::config::ControllerConfig::load(file) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let Some(marker) = loaded.fault_marker_path.map(FaultMarker::new) else {
        println!(
            "{}: no [supervision] fault_marker: nothing recorded",
            file.display()
        );
        return ExitCode::SUCCESS;
    };
    let Ok(result) = std::env::var("SERVICE_RESULT") else {
        eprintln!("error: $SERVICE_RESULT is not set (run this from systemd's ExecStopPost=)");
        return ExitCode::from(2);
    };
    let code = std::env::var("EXIT_CODE").unwrap_or_default();
    let status = std::env::var("EXIT_STATUS").unwrap_or_default();
    if result == "success" || (code == "exited" && status == "2") {
        return ExitCode::SUCCESS;
    }
    match marker.read() {
        Ok(Some(_)) => ExitCode::SUCCESS, // the process recorded the fault itself
        Ok(None) => match marker.record(&format!(
            "systemd: SERVICE_RESULT={result} EXIT_CODE={code} EXIT_STATUS={status}"
        )) {
            Ok(()) => {
                println!("fault recorded in {}", marker.path().display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Subgoal validity when re-sent from the command line (s).
const CLI_SUBGOAL_VALIDITY_S: f64 = 0.5;

fn run(args: &RunArgs) -> ExitCode {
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
            if args.sim_time {
                drive(
                    ctrl,
                    robot,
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
                drive(ctrl, robot, clock, loop_now, args, &setup, Hw::default())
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
fn mock_robot(args: &RunArgs, setup: &Setup) -> Result<Option<MockRobot>, String> {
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
            .errors()
            .into_iter()
            .filter(|e| {
                matches!(e, rgf_hal::config::ConfigError::Invalid { field, .. }
                    if *field == "mock.arm.initial_positions")
            })
            .map(|e| e.to_string())
            .collect();
        if !errors.is_empty() {
            return Err(format!("--mock-arm: {}", errors.join("; ")));
        }
    }
    let mut robot = MockRobot::from_config(&hal);
    if let Some(p) = args.mock_pose {
        robot.base_mut().set_pose(p);
    }
    Ok(Some(robot))
}

/// Longest `--duration` (s): 31 years; beyond, time arithmetic would overflow.
const MAX_DURATION_S: f64 = 1e9;

/// Installs the supervisor (panic hook, signals, systemd watchdog) and decides whether to
/// start paused: `[supervision] start_paused_after_fault` and the fault marker exists.
fn supervise(args: &RunArgs, setup: &Setup) -> Result<bool, String> {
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
    let notifier = match rgf_controller::sd_notify::Notifier::from_env() {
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
struct Ran {
    report: LoopReport,
    paused_subgoals: u64,
    /// The drivers' stop after the loop (`deactivate`, `shutdown`) failed: why. The loop's
    /// report still stands (e.g. the bus went off: the loop stopped on it, and the stop
    /// commands could not be sent either).
    finish_error: Option<String>,
}

/// Runs the loop (`f`); a panic inside it (fabric, driver) is caught here and the HAL's
/// stop path run: `deactivate` ramps to zero within the acceleration limits and disables.
fn guarded<R: Robot, C: Clock>(
    robot: &mut R,
    clock: &mut C,
    f: impl FnOnce(&mut R, &mut C) -> Ran,
) -> Result<Ran, String> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| f(robot, clock))) {
        Ok(r) => Ok(r),
        Err(_) => {
            let stop = match robot.deactivate(clock) {
                Ok(()) => "deactivated (ramped to zero)".to_string(),
                Err(e) => format!("deactivate failed: {e}"),
            };
            tracing::error!("fault: the loop panicked; drivers {stop}");
            Err(format!("the loop panicked; drivers {stop}"))
        }
    }
}

/// The per-tick hook's supervision part (RT-safe: atomics only): count the tick for the
/// watchdog, apply an operator's resume.
fn supervise_tick(c: &mut Controller) {
    supervisor::tick();
    if supervisor::take_resume() {
        c.set_paused(false);
    }
}

#[cfg(feature = "ros2")]
type BridgeReport = rgf_controller::ros::bridge::BridgeReport;
#[cfg(not(feature = "ros2"))]
type BridgeReport = ();
/// The drivers the ROS 2 thread serves besides the bridge's own topics.
#[cfg(feature = "ros2")]
type Hw = rgf_controller::ros::hw::Hardware;
#[cfg(not(feature = "ros2"))]
type Hw = ();

/// The real robot: KinovaArm (ros2_kortex) plus the base hal.toml names, over the wall
/// clock, with the ROS 2 thread serving the drivers' topics.
#[cfg(feature = "ros2")]
fn drive_real(
    ctrl: Controller,
    args: &RunArgs,
    setup: &Setup,
) -> Result<(Ran, Option<BridgeReport>), String> {
    use rgf_controller::app::arm_joint_names;
    use rgf_controller::ros::hw::{ArmSide, BaseSide, Hardware};
    use rgf_hal::cmd_vel::CmdVelBase;
    use rgf_hal::config::BaseDriver;
    use rgf_hal::dingo::{DingoBase, DingoParams};
    use rgf_hal::kinova::{KinovaArm, KinovaParams};
    use rgf_hal::BaseArm;
    let hal = &setup.hal;
    let (arm, arm_link) = KinovaArm::new(KinovaParams::from_config(&hal.kinova));
    let arm_side = ArmSide::from_config(arm_link, hal, &arm_joint_names(&setup.model));
    let clock = MonotonicClock::new();
    let now = move || clock.now();
    if !args.json {
        println!(
            "arm: ros2_kortex, joint states {} → {} {}",
            arm_side.joint_state_topic,
            hal.kinova.command_mode,
            if hal.kinova.command_mode == "velocity" {
                &arm_side.velocity_topic
            } else {
                &arm_side.trajectory_topic
            }
        );
    }
    match hal.base.driver() {
        BaseDriver::Can => {
            if !args.json {
                println!("base: Dingo over SocketCAN {}", hal.dingo.interface);
            }
            let base =
                DingoBase::socketcan(DingoParams::from_config(&hal.dingo), &hal.dingo.interface);
            let hw = Hardware {
                arm: Some(arm_side),
                base: None,
            };
            drive(
                ctrl,
                BaseArm::new(base, arm),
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
            };
            drive(
                ctrl,
                BaseArm::new(base, arm),
                clock,
                Some(&now),
                args,
                setup,
                hw,
            )
        }
    }
}

#[cfg(not(feature = "ros2"))]
fn drive_real(
    _: Controller,
    _: &RunArgs,
    _: &Setup,
) -> Result<(Ran, Option<BridgeReport>), String> {
    Err("--hal dingo-kinova needs the `ros2` feature".into())
}

#[derive(serde::Serialize)]
struct Output<'a> {
    #[serde(flatten)]
    report: &'a LoopReport,
    #[serde(skip_serializing_if = "Option::is_none")]
    ros: Option<&'a BridgeReport>,
    /// Started paused after a fault.
    started_paused: bool,
    /// Subgoals ignored while paused.
    paused_subgoals: u64,
    /// The drivers' stop after the loop failed: why (none: it did not).
    finish_error: Option<&'a str>,
}

#[cfg(feature = "ros2")]
fn print_bridge(b: &BridgeReport) {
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
fn print_bridge(_: &BridgeReport) {}

fn print_report(r: &LoopReport) {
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
fn drive<R: Robot, C: Clock>(
    ctrl: Controller,
    robot: R,
    clock: C,
    ros_clock: Option<&(dyn Fn() -> Time + Sync)>,
    args: &RunArgs,
    setup: &Setup,
    hw: Hw,
) -> Result<(Ran, Option<BridgeReport>), String> {
    #[cfg(feature = "ros2")]
    if let Some(loop_now) = ros_clock {
        return drive_ros(ctrl, robot, clock, loop_now, args, setup, hw).map(|(r, b)| (r, Some(b)));
    }
    let _ = (ros_clock, hw);
    drive_local(ctrl, robot, clock, args, setup).map(|r| (r, None))
}

fn realtime(args: &RunArgs, setup: &Setup) {
    let cfg = &setup.loaded.config.rt;
    if !args.sim_time && cfg.realtime {
        let rt = setup_realtime(cfg.priority, cfg.lock_memory);
        for w in &rt.warnings {
            tracing::warn!("{w}");
        }
    }
}

fn start<R: Robot, C: Clock>(robot: &mut R, clock: &mut C) -> Result<(), String> {
    robot
        .configure(clock)
        .map_err(|e| format!("configure: {e}"))?;
    robot.activate(clock).map_err(|e| format!("activate: {e}"))
}

fn finish<R: Robot, C: Clock>(robot: &mut R, clock: &mut C) -> Result<(), String> {
    robot
        .deactivate(clock)
        .map_err(|e| format!("deactivate: {e}"))?;
    robot.shutdown(clock).map_err(|e| format!("shutdown: {e}"))
}

/// The loop with the ROS 2 bridge on a second thread; the bridge is up (its DDS threads
/// started) before the RT setup, so none of them inherits SCHED_FIFO.
#[cfg(feature = "ros2")]
fn drive_ros<R: Robot, C: Clock>(
    mut ctrl: Controller,
    mut robot: R,
    mut clock: C,
    loop_now: &(dyn Fn() -> Time + Sync),
    args: &RunArgs,
    setup: &Setup,
    hw: Hw,
) -> Result<(Ran, BridgeReport), String> {
    use rgf_controller::ros::{bridge, node};
    let rc = &setup.loaded.config;
    let bcfg = bridge::BridgeConfig {
        namespace: args.ns.clone().unwrap_or_else(|| rc.ros.namespace.clone()),
        domain_id: node::domain_id(rc.ros.domain_id)?,
        peers: args.peers.clone(),
        limits: rgf_controller::rt::input::InputLimits {
            workspace_min: rc.input.workspace_min,
            workspace_max: rc.input.workspace_max,
            max_age_s: rc.input.max_age_s,
        },
        fixed_subgoal: args.subgoal,
        fixed_validity_s: CLI_SUBGOAL_VALIDITY_S,
        diagnostics_period_s: 0.5,
        operator: setup.hal.operator.clone(),
    };
    let mut inputs: Queue<Input, { rgf_controller::rt::input::INPUT_QUEUE }> = Queue::new();
    let (mut tx, mut rx) = inputs.split();
    let mut telemetry: Queue<Telemetry, 64> = Queue::new();
    let (mut tel_tx, mut tel_rx) = telemetry.split();
    let stop = supervisor::stop_flag();
    let done = AtomicBool::new(false);
    std::thread::scope(|s| {
        let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel(1);
        let (bcfg, model, done) = (&bcfg, &setup.model, &done);
        let h = std::thread::Builder::new()
            .name("ros-bridge".into())
            .spawn_scoped(s, move || {
                bridge::run(
                    bcfg,
                    model,
                    hw,
                    &mut tx,
                    &mut tel_rx,
                    loop_now,
                    done,
                    ready_tx,
                )
            })
            .map_err(|e| format!("bridge thread: {e}"))?;
        match ready_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => {
                let _ = h.join();
                return Err(format!("ROS 2: {e} (run with --no-ros to go without)"));
            }
            Err(_) => return Err("ROS 2 bridge thread died".into()),
        }
        if !args.json {
            println!(
                "ROS 2: /{} on domain {}, peers {:?}",
                bcfg.namespace, bcfg.domain_id, bcfg.peers
            );
        }
        realtime(args, setup);
        // Activation (the arm waits for its first joint state) and deactivation (the stop
        // commands) need the bridge running.
        let result = start(&mut robot, &mut clock).and_then(|()| {
            let until = args
                .duration
                .map(|d| clock.now() + Duration::from_secs_f64(d));
            let opts = RunOptions {
                until,
                stop,
                sim_time: false,
            };
            guarded(&mut robot, &mut clock, |robot, clock| {
                let report = run_loop(
                    &mut ctrl,
                    robot,
                    clock,
                    &mut rx,
                    Some(&mut tel_tx),
                    &mut |_, c| supervise_tick(c),
                    &opts,
                );
                Ran {
                    report,
                    paused_subgoals: ctrl.stats.paused_subgoals,
                    finish_error: None,
                }
            })
        });
        let finished = match &result {
            Ok(_) => finish(&mut robot, &mut clock),
            Err(_) => Ok(()),
        };
        done.store(true, Ordering::Release);
        let b = h
            .join()
            .map_err(|_| "ROS 2 bridge thread panicked".to_string())?;
        let mut report = result?;
        report.finish_error = finished.err();
        Ok((report, b))
    })
}

/// One progress line's worth of loop state: plain data, copied on the RT thread into a
/// lock-free queue and formatted and printed by the progress thread.
#[derive(Debug, Clone, Copy)]
struct Progress {
    /// Seconds since the loop started.
    t: f64,
    mode: rgf_controller::rt::Mode,
    ee: [f64; 3],
    clearance: f64,
}

fn drive_local<R: Robot, C: Clock>(
    mut ctrl: Controller,
    mut robot: R,
    mut clock: C,
    args: &RunArgs,
    setup: &Setup,
) -> Result<Ran, String> {
    let mut inputs: Queue<Input, { rgf_controller::rt::input::INPUT_QUEUE }> = Queue::new();
    let (mut tx, mut rx) = inputs.split();
    let mut telemetry: Queue<Telemetry, 64> = Queue::new();
    let (mut tel_tx, mut tel_rx) = telemetry.split();
    let mut progress: Queue<Progress, 16> = Queue::new();
    let (mut prog_tx, mut prog_rx) = progress.split();
    let stop = supervisor::stop_flag();
    let subgoal = args.subgoal;
    let verbose = !args.json;
    let done = AtomicBool::new(false);
    // The printer is started before the RT setup, so it does not inherit SCHED_FIFO.
    let report = std::thread::scope(|s| {
        let done = &done;
        let printer = std::thread::Builder::new()
            .name("progress".into())
            .spawn_scoped(s, move || loop {
                // Read the flag first: what was queued before it was set is printed below.
                let finished = done.load(Ordering::Acquire);
                while let Some(p) = prog_rx.dequeue() {
                    print_progress(&p, subgoal);
                }
                if finished {
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            });
        realtime(args, setup);
        let report = start(&mut robot, &mut clock).and_then(|()| {
            let start = clock.now();
            let until = args.duration.map(|d| start + Duration::from_secs_f64(d));
            let mut seq = 0u64;
            let mut last_sent: Option<Time> = None;
            let mut last_print = start;
            // The command-line subgoal is re-sent at 10 Hz through the same queue a
            // planner uses; without ROS 2 the command line is also the robot's perception
            // and declares the world free (`[input] obstacles_required`). Once a second (loop time) the newest telemetry sample is copied
            // into the progress queue: the RT thread neither formats nor prints.
            let mut hook = |now: Time, c: &mut Controller| {
                supervise_tick(c);
                if let Some(p) = subgoal {
                    if last_sent.is_none_or(|t| now.secs_since(t) >= 0.1) {
                        seq += 1;
                        let _ = tx.enqueue(Input::Subgoal(Subgoal::at(
                            seq,
                            now,
                            CLI_SUBGOAL_VALIDITY_S,
                            p,
                        )));
                        let free = ObstacleSet {
                            source: Source::Perception,
                            stamp: now,
                            obstacles: heapless::Vec::new(),
                        };
                        let _ = tx.enqueue(Input::Obstacles(free));
                        last_sent = Some(now);
                    }
                }
                while let Some(t) = tel_rx.dequeue() {
                    if verbose && t.now.secs_since(last_print) >= 1.0 {
                        last_print = t.now;
                        // Queue full (the printer is behind): this line is skipped.
                        let _ = prog_tx.enqueue(Progress {
                            t: t.now.secs_since(start),
                            mode: t.mode,
                            ee: t.ee,
                            clearance: t.min_clearance,
                        });
                    }
                }
            };
            let opts = RunOptions {
                until,
                stop,
                sim_time: args.sim_time,
            };
            guarded(&mut robot, &mut clock, |robot, clock| {
                let report = run_loop(
                    &mut ctrl,
                    robot,
                    clock,
                    &mut rx,
                    Some(&mut tel_tx),
                    &mut hook,
                    &opts,
                );
                Ran {
                    report,
                    paused_subgoals: ctrl.stats.paused_subgoals,
                    finish_error: None,
                }
            })
        });
        done.store(true, Ordering::Release);
        if let Ok(h) = printer {
            let _ = h.join();
        }
        report
    })?;
    let mut report = report;
    report.finish_error = finish(&mut robot, &mut clock).err();
    Ok(report)
}

/// The once-a-second progress line (progress thread).
fn print_progress(p: &Progress, subgoal: Option<[f64; 3]>) {
    let err = subgoal
        .map(|g| {
            let d: f64 = (0..3).map(|i| (p.ee[i] - g[i]).powi(2)).sum();
            format!(" · error {:.3} m", d.sqrt())
        })
        .unwrap_or_default();
    println!(
        "t = {:5.1} s · {:?} · tool at ({:+.3}, {:+.3}, {:+.3}){err} · clearance {:.3} m",
        p.t, p.mode, p.ee[0], p.ee[1], p.ee[2], p.clearance
    );
}
