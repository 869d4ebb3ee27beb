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
//! queues ([`rgf_ros::hw`]).
//!
//! The run itself (wiring, threads, signals, the bridge, reports) is
//! [`rgf_controller::app::run`]; this file is the command line.

use clap::{Parser, Subcommand};
use rgf_controller::app::cli::RunArgs;
use rgf_controller::app::commands::{check_config, record_fault_after_exit};
use rgf_controller::app::run::run;
use std::path::PathBuf;
use std::process::ExitCode;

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

fn main() -> ExitCode {
    let cli = Cli::parse();
    rgf_controller::logging::init();
    match cli.cmd {
        Some(Cmd::CheckConfig { file }) => check_config(&file),
        Some(Cmd::RecordFault { file }) => record_fault_after_exit(&file),
        None => run(&cli.run),
    }
}
