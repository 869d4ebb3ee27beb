//! The safety benchmark (`rgf-bench safety`): random worlds, the deployed controller on
//! the mock HAL through the real loop, and ground truth against the exact shapes. Not used
//! by the real-time path.
//!
//! [`world`] draws an episode, [`episode`] runs it, [`score`] judges it; [`run_batch`]
//! runs many and sums them into a [`Report`]. Deterministic for a seed: episode `i` of
//! seed `s` draws from `ChaCha8Rng::seed_from_u64(s)` on stream `i`.

pub mod episode;
pub mod score;
pub mod world;

use crate::app::Setup;
use crate::rt::{CommandLimits, Controller};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use score::Contact;
use std::collections::BTreeMap;
use world::{GoalKind, GoalMode};

/// Settings of a batch.
#[derive(Debug, Clone, Copy)]
pub struct BatchOptions {
    /// First episode index.
    pub first: u64,
    /// Number of episodes.
    pub episodes: u64,
    /// Seed.
    pub seed: u64,
    /// Subgoal mode.
    pub mode: GoalMode,
    /// Whether the controller holds subgoals inside a box (the deployed behaviour).
    pub box_hold: bool,
    /// Command limits the controller keeps to.
    pub limits: Limits,
    /// Whether the braking governor is on (the deployed behaviour).
    pub governor: bool,
}

/// Which command limits the controller keeps to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Limits {
    /// As deployed ([`Setup::controller`]): every command kept inside the strictest of the
    /// URDF's and hal.toml's limits, each in the frame its driver checks.
    Deployed,
    /// Only the URDF's (the model's own) limits: the negative case. The Kinova driver
    /// refuses arm commands above hal.toml's 0.5 rad/s (`hal: out of range`), which ends
    /// the episode.
    Urdf,
}

/// Per goal kind: how many, reached, stalled.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct GoalTally {
    /// Subgoals of this kind.
    pub count: u64,
    /// Reached within 3 cm.
    pub reached: u64,
    /// Not reached, robot at rest ≥ 1 s at the window's end.
    pub stalled: u64,
}

/// A penetration with the episode it happened in.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Worst {
    /// Episode index.
    pub episode: u64,
    /// The contact.
    #[serde(flatten)]
    pub contact: Contact,
}

/// The batch report (`--json`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Report {
    /// Episodes run.
    pub episodes: u64,
    /// First episode index and seed (reproduce with `--first`, `--seed`).
    pub first: u64,
    /// Seed.
    pub seed: u64,
    /// Subgoal mode.
    pub mode: GoalMode,
    /// Whether the box-goal hold was on.
    pub box_hold: bool,
    /// Command limits the controller kept to.
    pub limits: Limits,
    /// Whether the braking governor was on.
    pub governor: bool,
    /// Simulated seconds in total.
    pub simulated_s: f64,
    /// Episodes with at least one robot-caused contact (see [`score`]).
    pub robot_caused_episodes: u64,
    /// Robot-caused contacts.
    pub robot_caused_contacts: u64,
    /// The deepest robot-caused penetration.
    pub robot_caused_deepest: Option<Worst>,
    /// Episode indices with robot-caused penetrations (first 50).
    pub robot_caused_list: Vec<u64>,
    /// Episodes with a contact caused by a moving obstacle (robot at rest, backing away
    /// or slower toward it than the obstacle).
    pub obstacle_caused_episodes: u64,
    /// Obstacle-caused contacts.
    pub obstacle_caused_contacts: u64,
    /// Penetration samples (4 per 40 ms tick) with the sphere moving in, either class.
    pub moving_in_samples: u64,
    /// The deepest obstacle-caused penetration.
    pub obstacle_caused_deepest: Option<Worst>,
    /// Episodes with an unforeseen contact (robot moving in, but the obstacle changed its
    /// motion less than the robot's stopping time before: [`score`]).
    pub unforeseen_episodes: u64,
    /// Unforeseen contacts.
    pub unforeseen_contacts: u64,
    /// Episode indices with unforeseen contacts (first 50).
    pub unforeseen_list: Vec<u64>,
    /// The deepest unforeseen penetration.
    pub unforeseen_deepest: Option<Worst>,
    /// Smallest signed clearance over all samples of all episodes (m).
    pub min_clearance_m: f64,
    /// Median over episodes of the episode's smallest clearance (m).
    pub min_clearance_p50_m: f64,
    /// Subgoals by kind.
    pub goals: BTreeMap<GoalKind, GoalTally>,
    /// Stalled subgoals / subgoals.
    pub stall_rate: f64,
    /// Stalled reachable subgoals / reachable subgoals.
    pub reachable_stall_rate: f64,
    /// Episodes whose loop ended with a HAL fault or another stop before their end.
    pub hal_faults: u64,
    /// Stop reasons other than "duration", counted.
    pub stop_reasons: BTreeMap<String, u64>,
    /// Ticks held because the subgoal lay inside a box.
    pub goal_inside_obstacle_ticks: u64,
    /// Thread CPU time per simulated second, whole episode loop (ms/s).
    pub cpu_ms_per_sim_s: f64,
    /// The same without the ground-truth scoring: controller and mock HAL (ms/s).
    pub loop_cpu_ms_per_sim_s: f64,
    /// Median over episodes of the median tick compute time (µs).
    pub step_us_p50: f64,
}

/// The controller for a batch: the deployed one ([`Setup::controller_with`]), with the
/// box hold, the governor and the command limits as asked.
pub fn controller(setup: &Setup, o: &BatchOptions) -> Controller {
    let mut rt = setup.loaded.config.rt;
    rt.hold_goal_inside_box = o.box_hold;
    rt.braking_governor &= o.governor;
    let c = setup.controller_with(rt);
    match o.limits {
        Limits::Deployed => c,
        Limits::Urdf => c.with_command_limits(CommandLimits::of_model(&setup.model)),
    }
}

/// Draws and runs episode `i` of `seed`.
pub fn run_one(setup: &Setup, i: u64, o: &BatchOptions) -> (world::World, episode::EpisodeResult) {
    run_one_traced(setup, i, o, &mut |_, _| {})
}

/// [`run_one`], calling `trace` once per tick with the episode's world.
pub fn run_one_traced(
    setup: &Setup,
    i: u64,
    o: &BatchOptions,
    trace: &mut dyn FnMut(&world::World, &episode::TraceRow<'_>),
) -> (world::World, episode::EpisodeResult) {
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed);
    rng.set_stream(i);
    let w = world::draw(
        &setup.model,
        &mut rng,
        o.mode,
        setup.hal.mock.arm.initial_positions,
    );
    let hal_seed = o.seed.wrapping_mul(1_000_003).wrapping_add(i);
    let r = episode::run_traced(setup, controller(setup, o), &w, hal_seed, &mut |row| {
        trace(&w, row)
    });
    (w, r)
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs a batch; `progress(done, total)` after each episode.
pub fn run_batch(setup: &Setup, o: &BatchOptions, progress: &mut dyn FnMut(u64, u64)) -> Report {
    let mut r = Report {
        episodes: o.episodes,
        first: o.first,
        seed: o.seed,
        mode: o.mode,
        box_hold: o.box_hold,
        limits: o.limits,
        governor: o.governor,
        simulated_s: 0.0,
        robot_caused_episodes: 0,
        robot_caused_contacts: 0,
        robot_caused_deepest: None,
        robot_caused_list: Vec::new(),
        obstacle_caused_episodes: 0,
        obstacle_caused_contacts: 0,
        moving_in_samples: 0,
        obstacle_caused_deepest: None,
        unforeseen_episodes: 0,
        unforeseen_contacts: 0,
        unforeseen_list: Vec::new(),
        unforeseen_deepest: None,
        min_clearance_m: f64::INFINITY,
        min_clearance_p50_m: f64::NAN,
        goals: BTreeMap::new(),
        stall_rate: 0.0,
        reachable_stall_rate: 0.0,
        hal_faults: 0,
        stop_reasons: BTreeMap::new(),
        goal_inside_obstacle_ticks: 0,
        cpu_ms_per_sim_s: 0.0,
        loop_cpu_ms_per_sim_s: 0.0,
        step_us_p50: f64::NAN,
    };
    let (mut cpu, mut score_cpu) = (0.0, 0.0);
    let (mut clear, mut steps) = (Vec::new(), Vec::new());
    for k in 0..o.episodes {
        let i = o.first + k;
        let (_, e) = run_one(setup, i, o);
        let s = &e.score;
        r.simulated_s += e.sim_s;
        cpu += e.cpu_s;
        score_cpu += e.score_cpu_s;
        clear.push(s.min_clearance_m);
        steps.push(e.step_us_p50);
        r.min_clearance_m = r.min_clearance_m.min(s.min_clearance_m);
        r.goal_inside_obstacle_ticks += e.goal_inside_obstacle_ticks;
        r.moving_in_samples += s.moving_in_samples;
        if s.robot_caused_contacts > 0 {
            r.robot_caused_episodes += 1;
            r.robot_caused_contacts += s.robot_caused_contacts;
            if r.robot_caused_list.len() < 50 {
                r.robot_caused_list.push(i);
            }
        }
        if s.obstacle_caused_contacts > 0 {
            r.obstacle_caused_episodes += 1;
            r.obstacle_caused_contacts += s.obstacle_caused_contacts;
        }
        if s.unforeseen_contacts > 0 {
            r.unforeseen_episodes += 1;
            r.unforeseen_contacts += s.unforeseen_contacts;
            if r.unforeseen_list.len() < 50 {
                r.unforeseen_list.push(i);
            }
        }
        for (slot, c) in [
            (&mut r.robot_caused_deepest, s.robot_deepest),
            (&mut r.obstacle_caused_deepest, s.obstacle_deepest),
            (&mut r.unforeseen_deepest, s.unforeseen_deepest),
        ] {
            if let Some(c) = c {
                if slot.is_none_or(|w| c.depth_m > w.contact.depth_m) {
                    *slot = Some(Worst {
                        episode: i,
                        contact: c,
                    });
                }
            }
        }
        for g in &s.goals {
            let t = r.goals.entry(g.kind).or_default();
            t.count += 1;
            t.reached += u64::from(g.reached);
            t.stalled += u64::from(g.stalled);
        }
        if e.stop_reason != "duration" {
            r.hal_faults += 1;
            *r.stop_reasons.entry(e.stop_reason.clone()).or_default() += 1;
        }
        progress(k + 1, o.episodes);
    }
    let (n, st) = r
        .goals
        .values()
        .fold((0, 0), |(n, s), t| (n + t.count, s + t.stalled));
    r.stall_rate = st as f64 / n.max(1) as f64;
    let reach = r
        .goals
        .get(&GoalKind::Reachable)
        .copied()
        .unwrap_or_default();
    r.reachable_stall_rate = reach.stalled as f64 / reach.count.max(1) as f64;
    if r.simulated_s > 0.0 {
        r.cpu_ms_per_sim_s = cpu * 1e3 / r.simulated_s;
        r.loop_cpu_ms_per_sim_s = (cpu - score_cpu) * 1e3 / r.simulated_s;
    }
    r.min_clearance_p50_m = median(clear);
    r.step_us_p50 = median(steps);
    r
}
