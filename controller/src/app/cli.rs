//! The controller process's command line: which config, which hardware, and the options
//! of a run (`rgf-controller [OPTIONS]`, [`RunArgs`]).

use clap::ValueEnum;
use std::path::PathBuf;

#[derive(ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum HalKind {
    /// The simulated Dingo + Gen3 Lite (real drivers over simulated devices).
    Mock,
    /// The real robot: Gen3 Lite through ros2_kortex, Dingo over SocketCAN or Clearpath's
    /// cmd_vel (hal.toml `[base] driver`). Needs ROS 2.
    DingoKinova,
}

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// The controller config.
    #[arg(long, default_value = "deploy/dinova/controller.toml")]
    pub config: PathBuf,
    /// Which hardware to drive.
    #[arg(long, value_enum, default_value = "mock")]
    pub hal: HalKind,
    /// A fixed end-effector subgoal X,Y,Z (world frame, m), re-sent at 10 Hz like a planner.
    #[arg(long, value_parser = parse_xyz, allow_hyphen_values = true)]
    pub subgoal: Option<[f64; 3]>,
    /// Run for this long (s, at most 1e9), then stop in a controlled way.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Resume after a fault: remove the fault marker (`[supervision] fault_marker`) and
    /// start unpaused. A running paused controller resumes on SIGUSR1.
    #[arg(long)]
    pub resume: bool,
    /// Run on simulated time as fast as possible (mock HAL only).
    #[arg(long)]
    pub sim_time: bool,
    /// Print one JSON object with the loop statistics at the end.
    #[arg(long)]
    pub json: bool,
    /// Without ROS 2 (e.g. under qemu user-mode emulation, which lacks IP_MULTICAST_IF).
    #[arg(long)]
    pub no_ros: bool,
    /// ROS 2 namespace of this robot (overrides `[ros] namespace`).
    #[arg(long)]
    pub ns: Option<String>,
    /// Another robot's namespace whose collision spheres are obstacles here (repeatable).
    #[arg(long = "peer")]
    pub peers: Vec<String>,
    /// Mock HAL only: the simulated base starts at X,Y,YAW (world frame, m and rad) instead
    /// of the origin (a scene's start pose; the DDS experiments place each robot so).
    #[arg(long, value_parser = parse_pose, allow_hyphen_values = true)]
    pub mock_pose: Option<[f64; 3]>,
    /// Mock HAL only: the simulated arm starts at these six joint positions (rad), instead
    /// of hal.toml's `[mock.arm] initial_positions`; checked against the same limits.
    #[arg(long, value_parser = parse_arm, allow_hyphen_values = true)]
    pub mock_arm: Option<[f64; 6]>,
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

pub fn parse_pose(s: &str) -> Result<[f64; 3], String> {
    let p = parse_numbers::<3>(s, "X,Y,YAW")?;
    if p[0].abs() > MAX_MOCK_POSE_M || p[1].abs() > MAX_MOCK_POSE_M {
        return Err(format!(
            "X,Y must be within ±{MAX_MOCK_POSE_M} m of the origin"
        ));
    }
    Ok(p)
}

pub fn parse_arm(s: &str) -> Result<[f64; 6], String> {
    parse_numbers::<6>(s, "Q1,...,Q6 (rad)")
}

/// Farthest `--mock-pose` from the origin (m): a floor plan, not a map.
const MAX_MOCK_POSE_M: f64 = 100.0;

pub fn parse_xyz(s: &str) -> Result<[f64; 3], String> {
    parse_numbers::<3>(s, "X,Y,Z")
}
