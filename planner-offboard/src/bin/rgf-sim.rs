//! `rgf-sim`: runs a scenario (several robots, each with its own mock HAL, 25 Hz fabrics
//! controller and 10 Hz grasp planner) on simulated time and prints the metrics.
//!
//! ```text
//! rgf-sim --scenario deploy/scenarios/deadlock-2.toml --mode rgf [--batch N --seed S]
//!         [--json] [--plot OUT.png] [--record OUT.mcap]
//! rgf-sim --scenario deploy/scenarios/deadlock-2.toml --mode rgf --transport dds [--batch N]
//! ```
//!
//! `--transport dds` runs the deployed processes instead (`rgf-controller --hal mock` and
//! `rgf-planner node` per robot, over DDS on `ROS_DOMAIN_ID`, in real time), this process
//! playing the world and scoring the run the same way ([`rgf_planner::sim::dds`]).

use clap::Parser;
use rgf_controller::app::Setup;
use rgf_controller::config::ConfigErrors;
use rgf_controller::proxies::proxy_spheres;
use rgf_planner::sim::{batch, dds, plot, record, run, Method, RunResult, Scenario, SimConfig};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "rgf-sim",
    about = "Simulate RGF scenarios: vanilla fabrics vs RGF"
)]
struct Args {
    /// Scenario file (TOML).
    #[arg(long)]
    scenario: PathBuf,
    /// Subgoal source.
    #[arg(long, value_enum, default_value = "rgf")]
    mode: Method,
    /// Run N seeded variations and print the summary.
    #[arg(long)]
    batch: Option<usize>,
    /// Seed of the (first) run.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print JSON (one run: the full metrics; batch: the summary).
    #[arg(long)]
    json: bool,
    /// Draw the top view and the clearance panel of the (first) run to this PNG.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Record the (first) run as MCAP with ROS 2 message schemas.
    #[arg(long)]
    record: Option<PathBuf>,
    /// Controller config (robot model, HAL/mock settings, fabric parameters).
    #[arg(long, default_value = "deploy/dinova/controller.toml")]
    config: PathBuf,
    /// Planner config (`planner.toml`, as the node reads it; the simulator runs it without
    /// the wall budget — `[solver] max_iter` bounds a solve — and counts cycles over it).
    #[arg(long, default_value = "deploy/dinova/planner.toml")]
    planner_config: PathBuf,
    /// Worker threads of a batch.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// With --batch: also print every run's result as one JSON line on stderr.
    #[arg(long)]
    runs_jsonl: bool,
    /// In process (the robots' code on simulated time) or over DDS (the deployed processes).
    #[arg(long, value_enum, default_value = "in-process")]
    transport: Transport,
    /// With `--transport dds`: how long the robots' processes may take to come up (s).
    #[arg(long, default_value_t = 30.0)]
    startup_timeout_s: f64,
    /// Only check: the scenario, the controller config (and everything it names) and the
    /// planner config; print every error with its file and field (exit 2) or "valid".
    #[arg(long)]
    check: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Transport {
    /// Every robot's planner cycle and controller loop body, called on simulated time.
    InProcess,
    /// The deployed processes over DDS, on the wall clock.
    Dds,
}

/// Every error of the scenario, the controller setup, the planner config and the
/// arguments, each naming its file and field (or flag); the loaded pieces when none.
fn load(a: &Args) -> Result<(Scenario, Setup, rgf_planner::config::NodeConfig), ConfigErrors> {
    let mut errors = ConfigErrors::new();
    let scenario = Scenario::load(&a.scenario)
        .map_err(|e| errors.append(e))
        .ok();
    let setup = Setup::load(&a.config).map_err(|e| errors.append(e)).ok();
    let planner = rgf_planner::config::NodeConfig::load(&a.planner_config)
        .map_err(|e| errors.append(e))
        .ok();
    if let (Some(s), Some(setup)) = (&scenario, &setup) {
        s.check_model(
            &setup.model,
            &mut errors.file(a.scenario.display().to_string()),
        );
    }
    let mut flags = errors.file("command line");
    flags.check(
        (1..=64).contains(&a.threads),
        "--threads",
        format!("{} must be in 1..=64", a.threads),
    );
    flags.check(a.batch != Some(0), "--batch", "0: at least one run");
    flags.check(
        a.startup_timeout_s.is_finite() && (1.0..=600.0).contains(&a.startup_timeout_s),
        "--startup-timeout-s",
        format!("{} must be in [1, 600] s", a.startup_timeout_s),
    );
    flags.check(
        !(a.transport == Transport::Dds && a.mode == Method::RgfWaypoints),
        "--mode",
        "rgf-waypoints has no deployed node: not with --transport dds",
    );
    match (scenario, setup, planner) {
        (Some(s), Some(setup), Some(p)) if errors.is_empty() => Ok((s, setup, p)),
        _ => Err(errors),
    }
}

fn main() -> ExitCode {
    let a = Args::parse();
    let (scenario, setup, node) = match load(&a) {
        Ok(l) => l,
        Err(errors) => {
            for e in &errors {
                eprintln!("rgf-sim: error: {e}");
            }
            eprintln!("rgf-sim: {} error(s)", errors.len());
            return ExitCode::from(2);
        }
    };
    if a.check {
        // A family is checked by drawing the layout of --seed (witnesses and all).
        let scene = match scenario.scene(&setup.model, setup.hal.mock.arm.initial_positions, a.seed)
        {
            Ok(s) => s,
            Err(e) => {
                eprintln!("rgf-sim: error: {}: {e}", a.scenario.display());
                return ExitCode::from(2);
            }
        };
        let family = if scenario.family.is_some() {
            format!("a family; seed {} draws", a.seed)
        } else {
            "valid".to_string()
        };
        println!(
            "{}: {family} ({} robots, {} objects, {} people), with {} and {}",
            a.scenario.display(),
            scene.robots.len(),
            scene.objects.len(),
            scene.people.len(),
            a.config.display(),
            a.planner_config.display()
        );
        return ExitCode::SUCCESS;
    }
    let mut cfg = SimConfig::new(node);
    let wall = Instant::now();
    let runs = if a.transport == Transport::Dds {
        cfg.trace = a.batch.is_none() || a.plot.is_some() || a.record.is_some();
        over_dds(&a, &setup, &cfg, &scenario)
    } else {
        in_process(&a, &setup, &mut cfg, &scenario).map(|r| (r, Vec::new()))
    };
    let runs = match runs {
        Ok(r) => r,
        Err(e) => {
            eprintln!("rgf-sim: {e}");
            return ExitCode::from(2);
        }
    };
    report(
        &a,
        &setup,
        &scenario,
        &runs.0,
        &runs.1,
        wall.elapsed().as_secs_f64(),
    )
}

/// The runs in process, in parallel for a batch.
fn in_process(
    a: &Args,
    setup: &Setup,
    cfg: &mut SimConfig,
    scenario: &Scenario,
) -> Result<Vec<RunResult>, String> {
    match a.batch {
        Some(n) => {
            cfg.trace = a.plot.is_some() || a.record.is_some();
            let bar = rgf_controller::progress::bar("rgf-sim", n as u64, "runs");
            let r = batch::run_batch(setup, cfg, scenario, a.mode, a.seed, n, a.threads, &|| {
                bar.inc(1)
            });
            bar.finish_and_clear();
            r
        }
        None => {
            let proxies = proxy_spheres(&setup.model);
            let scene =
                scenario.scene(&setup.model, setup.hal.mock.arm.initial_positions, a.seed)?;
            run::run(setup, &proxies, cfg, &scene, a.mode).map(|r| vec![r])
        }
    }
}

/// The runs over DDS, one after the other, and each run's process reports.
fn over_dds(
    a: &Args,
    setup: &Setup,
    cfg: &SimConfig,
    scenario: &Scenario,
) -> Result<(Vec<RunResult>, Vec<Vec<dds::ProcessReport>>), String> {
    let opts = dds::DdsOptions {
        bin_dir: dds::bin_dir()?,
        controller_config: a.config.clone(),
        planner_config: a.planner_config.clone(),
        log_dir: std::env::temp_dir().join(format!("rgf-sim-dds-{}", std::process::id())),
        startup_timeout_s: a.startup_timeout_s,
        domain_id: rgf_ros::node::domain_id(cfg.node.ros.domain_id)?,
    };
    let n = a.batch.unwrap_or(1);
    let bar = rgf_controller::progress::bar("rgf-sim over DDS", n as u64, "runs");
    let runs = dds::run_batch(setup, cfg, &opts, scenario, a.mode, a.seed, n, &|| {
        bar.inc(1)
    });
    bar.finish_and_clear();
    let runs = runs?;
    Ok(runs.into_iter().map(|r| (r.result, r.processes)).unzip())
}

/// Pictures, recordings and the printed result.
fn report(
    a: &Args,
    setup: &Setup,
    scenario: &Scenario,
    runs: &[RunResult],
    procs: &[Vec<dds::ProcessReport>],
    wall: f64,
) -> ExitCode {
    // A run as JSON, with its processes' reports when it ran over DDS.
    let json = |k: usize, pretty: bool| {
        let mut v = serde_json::to_value(&runs[k]).unwrap_or_default();
        if let (Some(p), Some(o)) = (procs.get(k), v.as_object_mut()) {
            o.insert(
                "processes".into(),
                serde_json::to_value(p).unwrap_or_default(),
            );
        }
        if pretty {
            serde_json::to_string_pretty(&v).unwrap_or_default()
        } else {
            v.to_string()
        }
    };
    let Some(first) = runs.first() else {
        eprintln!("rgf-sim: no runs");
        return ExitCode::from(2);
    };
    // The scene the first run ran in, for a picture or a recording (drawn again: a
    // family's draw is deterministic per seed).
    if a.plot.is_some() || a.record.is_some() {
        let scene = match scenario.scene(
            &setup.model,
            setup.hal.mock.arm.initial_positions,
            first.seed,
        ) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("rgf-sim: {e}");
                return ExitCode::from(2);
            }
        };
        if let Some(p) = &a.plot {
            match plot::draw(p, &scene, first) {
                Ok(()) => eprintln!("picture: {}", p.display()),
                Err(e) => {
                    eprintln!("rgf-sim: plot {}: {e}", p.display());
                    return ExitCode::from(1);
                }
            }
        }
        if let Some(p) = &a.record {
            match record::write(p, &setup.model, &scene, first) {
                Ok(()) => eprintln!("recording: {}", p.display()),
                Err(e) => {
                    eprintln!("rgf-sim: record {}: {e}", p.display());
                    return ExitCode::from(1);
                }
            }
        }
    }
    if a.batch.is_some() {
        if a.runs_jsonl {
            for k in 0..runs.len() {
                eprintln!("{}", json(k, false));
            }
        }
        let s = batch::summarize(&scenario.name, a.mode, a.seed, runs, wall);
        if a.json {
            println!("{}", serde_json::to_string_pretty(&s).unwrap_or_default());
        } else {
            println!(
                "{} {}: {} runs, success {:.0} % (95 % CI {:.0}-{:.0} %), collisions {}, deadlocks {}, \
                 time to grasp p50 {}, min clearance {:.3} m, planner p50 {} ms, {:.1} s wall",
                s.scenario,
                a.mode.name(),
                s.runs,
                100.0 * s.success_rate,
                100.0 * s.success_rate_ci95[0],
                100.0 * s.success_rate_ci95[1],
                s.collision_runs,
                s.deadlock_runs,
                s.time_to_grasp_s_p50
                    .map_or("-".into(), |t| format!("{t:.2} s")),
                s.min_clearance_m,
                s.planner_solve_ms_p50
                    .map_or("-".into(), |t| format!("{t:.1}")),
                s.wall_time_s
            );
        }
    } else if a.json {
        println!("{}", json(0, true));
    } else {
        println!(
            "{} {} seed {}: {} ({:.1} s simulated, {:.2} s wall)",
            first.scenario,
            a.mode.name(),
            first.seed,
            match first.success {
                1 => "success",
                -1 => "collision",
                -3 => "stopped by a HAL fault",
                _ => "not reached / deadlock",
            },
            first.sim_time_s,
            first.wall_time_s
        );
        for r in &first.robots {
            println!(
                "  {}: success {}, time to grasp {}, min clearance {:.3} m (table {:.3}, robots {:.3}, obstacles {:.3}), \
                 tool path {:.2} m, final error {:.3} m, planner {} cycles ({} failed, p50 {} ms), grasp angle {} -> {}",
                r.namespace,
                r.success,
                r.time_to_grasp_s.map_or("-".into(), |t| format!("{t:.2} s")),
                r.min_clearance_m,
                r.min_clearance_table_m,
                r.min_clearance_robots_m,
                r.min_clearance_obstacles_m,
                r.ee_path_length_m,
                r.final_position_error_m,
                r.planner_cycles,
                r.planner_failures,
                r.planner_solve_ms_p50.map_or("-".into(), |t| format!("{t:.1}")),
                r.grasp_angle_first_rad.map_or("-".into(), |t| format!("{t:.2}")),
                r.grasp_angle_final_rad.map_or("-".into(), |t| format!("{t:.2}")),
            );
        }
    }
    ExitCode::SUCCESS
}
