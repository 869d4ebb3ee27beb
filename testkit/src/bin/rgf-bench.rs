//! Benchmarks and checks for the fabrics controller.
//!
//! `rgf-bench golden FILE.json [--json]` compares against a reference golden file;
//! `rgf-bench fabrics --obstacles K [--spheres full|reference] [--json]` times the step;
//! `rgf-bench safety --episodes N --seed S [--mode vanilla|rgf] [--json]` runs the
//! deployed controller on random worlds and counts penetrations (`rgf_controller::safety`).

use clap::{Parser, Subcommand, ValueEnum};
use nalgebra::SVector;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rgf_controller::fabrics::{Fabric, FabricData, FabricParams, Goal, State};
use rgf_controller::model::Model;
use rgf_controller::safety::{self, world::GoalMode, BatchOptions, Limits};
use rgf_hal::alloc_count::{count, CountingAlloc};
use rgf_testkit::golden::Golden;
use rgf_testkit::scenario;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Counts every allocation of this process (the `fabrics` bench reads it just before and
/// after each step call).
#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

/// Which collision sphere set the `fabrics` bench uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Spheres {
    /// The deploy model's 31 spheres with its self-collision pairs, our default params.
    Full,
    /// The golden files' 8 link-origin spheres, the reference's params.
    Reference,
}

#[derive(Parser, Debug)]
#[command(
    name = "rgf-bench",
    about = "RGF fabrics benchmarks and reference checks"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Compare q̈ and rollouts with a reference golden file (rgf-fabrics-golden/1).
    Golden {
        /// The golden file.
        file: PathBuf,
        /// Folder holding the URDF the file names (default: deploy/dinova).
        #[arg(long)]
        urdf_dir: Option<PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Time the fabric step in a closed-loop run among random obstacles.
    Fabrics {
        /// Number of obstacles (0..=32).
        #[arg(long, default_value_t = 10)]
        obstacles: usize,
        /// Sphere set and parameters.
        #[arg(long, value_enum, default_value_t = Spheres::Full)]
        spheres: Spheres,
        /// Timed steps (after 1000 untimed warm-up steps).
        #[arg(long, default_value_t = 20_000)]
        steps: usize,
        /// New goal and obstacles every this many steps.
        #[arg(long, default_value_t = 300)]
        period: usize,
        /// RNG seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Random worlds, the deployed controller on the mock HAL: penetrations, clearance,
    /// stalls, HAL faults, CPU time.
    Safety {
        /// Episodes.
        #[arg(long, default_value_t = 100)]
        episodes: u64,
        /// First episode index (to reproduce one episode: --first I --episodes 1).
        #[arg(long, default_value_t = 0)]
        first: u64,
        /// Seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Subgoals: position only (vanilla) or with orientation as a planner sends (rgf).
        #[arg(long, value_enum, default_value_t = GoalMode::Vanilla)]
        mode: GoalMode,
        /// Switch off the controller's hold on subgoals inside a box.
        #[arg(long)]
        no_box_hold: bool,
        /// Command limits: the deployed ones, or only the URDF's (drivers refuse faster
        /// arm commands).
        #[arg(long, value_enum, default_value_t = Limits::Deployed)]
        limits: Limits,
        /// Switch off the braking governor.
        #[arg(long)]
        no_governor: bool,
        /// The controller config (default: deploy/dinova/controller.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Print one JSON object (else a pretty one).
        #[arg(long)]
        json: bool,
        /// Print episode `--first`'s world and result (debugging) instead of a batch.
        #[arg(long)]
        show: bool,
        /// With `--show`: one line per tick on stderr (time, mode, governor and limit
        /// factors, predicted and true clearance, measured/reference/commanded velocity).
        #[arg(long)]
        trace: bool,
    },
}

/// One `--trace` line: the closest sphere–obstacle pair at the measured state (ground
/// truth), the governor's view, and the velocities (measured, modelled reference, sent).
fn print_trace_row(
    model: &Model<9>,
    kin: &mut rgf_controller::kinematics::Data<9>,
    w: &safety::world::World,
    row: &safety::episode::TraceRow<'_>,
) {
    let s = row.telemetry;
    let (q, qd) = (SVector::from(s.q), SVector::from(s.qd));
    rgf_controller::kinematics::forward(model, kin, &q, &qd);
    rgf_controller::kinematics::spheres(model, kin);
    let mut best = (f64::INFINITY, 0, 0);
    for (i, sp) in model.spheres().iter().enumerate() {
        for (b, body) in w.bodies.iter().enumerate() {
            let d = body.at(row.t_s).shape.distance(&kin.spheres[i].p);
            let c = d.core - d.core_radius - sp.radius;
            if c < best.0 {
                best = (c, i, b);
            }
        }
    }
    let c = row.controller;
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:+.3}"))
            .collect::<Vec<_>>()
            .join(",")
    };
    let reference = c
        .governor
        .reference()
        .map(|r| fmt(r.as_slice()))
        .unwrap_or_default();
    eprintln!(
        "t {:.2} {:?} gov {:.3} lim {:.3} pred {:+.4} true {:+.4} (sphere {} body {}) qd [{}] ref [{}] cmd [{}] q [{}] rest [{}]",
        row.t_s,
        s.mode,
        c.last_speed_scale,
        c.last_limit_scale,
        c.governor.predicted_clearance_m,
        best.0,
        best.1,
        best.2,
        fmt(&s.qd),
        reference,
        fmt(&s.cmd),
        fmt(&s.q),
        fmt(c.governor.predicted_rest.as_slice())
    );
}

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Safety {
            episodes,
            first,
            seed,
            mode,
            no_box_hold,
            limits,
            no_governor,
            config,
            json,
            show,
            trace,
        } => {
            let path = config.unwrap_or_else(|| repo_root().join("deploy/dinova/controller.toml"));
            let setup = match rgf_controller::app::Setup::load(&path) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            let o = BatchOptions {
                first,
                episodes,
                seed,
                mode,
                box_hold: !no_box_hold,
                limits,
                governor: !no_governor,
            };
            if show {
                let mut kin = rgf_controller::kinematics::Data::new(&setup.model);
                let mut print = |w: &safety::world::World, row: &safety::episode::TraceRow<'_>| {
                    if trace {
                        print_trace_row(&setup.model, &mut kin, w, row);
                    }
                };
                let (w, r) = safety::run_one_traced(&setup, first, &o, &mut print);
                println!("{w:#?}");
                println!("{}", serde_json::to_string_pretty(&r).unwrap_or_default());
                return ExitCode::SUCCESS;
            }
            let bar = rgf_controller::progress::bar("safety", o.episodes, "episodes");
            let mut progress = |done: u64, _total: u64| bar.set_position(done);
            let rep = safety::run_batch(&setup, &o, &mut progress);
            bar.finish_and_clear();
            let out = if json {
                serde_json::to_string(&rep)
            } else {
                serde_json::to_string_pretty(&rep)
            };
            match out {
                Ok(s) => {
                    println!("{s}");
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("error: {e}");
                    ExitCode::from(2)
                }
            }
        }
        Cmd::Fabrics {
            obstacles,
            spheres,
            steps,
            period,
            seed,
            json,
        } => match bench_fabrics(obstacles, spheres, steps, period.max(1), seed, json) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::from(2)
            }
        },
        Cmd::Golden {
            file,
            urdf_dir,
            json,
        } => {
            let dir = urdf_dir.unwrap_or_else(|| repo_root().join("deploy/dinova"));
            let g = match Golden::load(&file, &dir) {
                Ok(g) => g,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            let rep = match g.check() {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            };
            if json {
                println!(
                    "{}",
                    serde_json::to_string(&rep).expect("report serializes")
                );
            } else {
                println!("{}: {rep:#?}", g.name);
            }
            if rep.failures > 0 {
                ExitCode::FAILURE
            } else {
                ExitCode::SUCCESS
            }
        }
    }
}

/// Percentile (nearest rank) of sorted values.
fn pct(sorted: &[u64], p: f64) -> u64 {
    if sorted.is_empty() {
        return 0;
    }
    let i = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[i.clamp(1, sorted.len()) - 1]
}

/// The closed-loop workload: double integrator at dt = 0.01 s driven by the command's
/// velocity, position goal, `k` spheres around the robot (half near the tool-to-goal
/// path, the golden recipe; half scattered within 1.5 m), all re-drawn every `period`
/// steps from the current state. A step error counts and resets to a random state free
/// of self-collision. Only the step call is timed and its allocations counted.
fn bench_fabrics(
    k: usize,
    which: Spheres,
    steps: usize,
    period: usize,
    seed: u64,
    json: bool,
) -> Result<(), String> {
    if k > rgf_controller::fabrics::MAX_OBSTACLES {
        return Err(format!(
            "--obstacles {k}: at most {}",
            rgf_controller::fabrics::MAX_OBSTACLES
        ));
    }
    let root = repo_root();
    let (model, params): (Model<9>, FabricParams) = match which {
        Spheres::Full => (
            Model::load(&root.join("deploy/dinova/robot.toml")).map_err(|e| e.to_string())?,
            FabricParams::default(),
        ),
        Spheres::Reference => {
            let g = Golden::load(
                &root.join("testdata/golden/golden_obst2.json"),
                &root.join("deploy/dinova"),
            )?;
            (g.model, FabricParams::reference())
        }
    };
    let fabric = Fabric::new(params)?;
    let mut data = FabricData::new(&model);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dt = 0.01;
    let warmup = 1000;
    let mut st = State {
        q: scenario::random_free_q(&model, &mut data.kin, 0.02, &mut rng),
        qd: SVector::zeros(),
    };
    let scene = |q: &SVector<f64, 9>, data: &mut FabricData<9>, rng: &mut ChaCha8Rng| loop {
        let gp = scenario::random_goal(q, rng);
        let obs = scenario::obstacles_around(&model, &mut data.kin, q, &gp, k, 0.02, rng);
        if obs.len() == k {
            return (Goal::pose(&model, &fabric.params, gp, None), obs);
        }
    };
    let (mut goal, mut obs) = scene(&st.q, &mut data, &mut rng);
    let mut times: Vec<u64> = Vec::with_capacity(steps);
    let (mut allocs, mut errors, mut scenes, mut active) = (0u64, 0usize, 1usize, 0usize);
    let mut active_self = 0usize;
    let mut min_clearance = f64::INFINITY;
    for n in 0..warmup + steps {
        if n > 0 && n % period == 0 {
            (goal, obs) = scene(&st.q, &mut data, &mut rng);
            scenes += 1;
        }
        let a0 = count();
        let t0 = Instant::now();
        let r = fabric.step(&model, &mut data, &st, &goal, &obs, dt);
        let t1 = Instant::now();
        let a1 = count();
        let r = std::hint::black_box(r);
        if n >= warmup {
            times.push((t1 - t0).as_nanos() as u64);
            allocs += a1 - a0;
            active += data.report.active_leaves;
            active_self += data.report.active_self_pairs;
            min_clearance = min_clearance.min(data.report.min_clearance);
        }
        match r {
            Ok(c) => scenario::integrate(&mut st, &c, dt),
            Err(_) => {
                if n >= warmup {
                    errors += 1;
                }
                st = State {
                    q: scenario::random_free_q(&model, &mut data.kin, 0.02, &mut rng),
                    qd: SVector::zeros(),
                };
                (goal, obs) = scene(&st.q, &mut data, &mut rng);
                scenes += 1;
            }
        }
    }
    let mean = times.iter().sum::<u64>() as f64 / times.len().max(1) as f64;
    let loadavg = std::fs::read_to_string("/proc/loadavg").ok().and_then(|s| {
        s.split_whitespace()
            .next()
            .and_then(|v| v.parse::<f64>().ok())
    });
    times.sort_unstable();
    let out = serde_json::json!({
        "obstacles": k,
        "spheres": model.spheres().len(),
        "self_pairs": model.self_pairs().len(),
        "params": match which { Spheres::Full => "default", Spheres::Reference => "reference" },
        "steps": times.len(),
        "step_ns_p50": pct(&times, 50.0),
        "step_ns_p90": pct(&times, 90.0),
        "step_ns_p99": pct(&times, 99.0),
        "step_ns_p999": pct(&times, 99.9),
        "step_ns_max": times.last().copied().unwrap_or(0),
        "step_ns_mean": mean.round(),
        "allocs_per_step": allocs as f64 / times.len().max(1) as f64,
        "errors": errors,
        "scenes": scenes,
        "active_leaves_mean": active as f64 / times.len().max(1) as f64,
        "active_self_pairs_mean": active_self as f64 / times.len().max(1) as f64,
        "min_clearance": min_clearance,
        "calib_dep_madd_ns": calibrate(),
        "loadavg_1min": loadavg,
    });
    if json {
        println!("{out}");
    } else {
        println!(
            "{}",
            serde_json::to_string_pretty(&out).map_err(|e| e.to_string())?
        );
    }
    Ok(())
}

/// Machine speed right now: ns per dependent multiply-add (≈ 2 ns on an idle 3 GHz
/// core; larger when the core is shared), so figures from a loaded machine can be read.
fn calibrate() -> f64 {
    let (b, c) = (
        std::hint::black_box(1.000_000_1f64),
        std::hint::black_box(1e-9f64),
    );
    let n = 20_000_000u32;
    let mut x = 1.0f64;
    let t = Instant::now();
    for _ in 0..n {
        x = x * b + c;
    }
    let dt = t.elapsed().as_secs_f64();
    std::hint::black_box(x);
    (dt * 1e9 / n as f64 * 1000.0).round() / 1000.0
}
