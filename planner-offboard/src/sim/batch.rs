//! Seeded batches: runs seeds S, S+1, …, S+N−1 on worker threads (results in seed order,
//! each run deterministic), and summarizes them.

use super::result::RunResult;
use super::run::{self, Method, SimConfig};
use super::scenario::Scenario;
use rgf_controller::app::Setup;
use rgf_controller::proxies::{proxy_spheres, Proxy};
use serde::Serialize;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Runs `n` seeds from `seed` on `threads` workers; `done()` after each run (a progress bar).
#[allow(clippy::too_many_arguments)]
pub fn run_batch(
    setup: &Setup,
    cfg: &SimConfig,
    scenario: &Scenario,
    mode: Method,
    seed: u64,
    n: usize,
    threads: usize,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<RunResult>, String> {
    let proxies: Vec<Proxy> = proxy_spheres(&setup.model);
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<Option<Result<RunResult, String>>>> =
        Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= n {
                    break;
                }
                let r = scenario
                    .scene(
                        &setup.model,
                        setup.hal.mock.arm.initial_positions,
                        seed + k as u64,
                    )
                    .and_then(|scene| run::run(setup, &proxies, cfg, &scene, mode));
                if let Ok(mut o) = out.lock() {
                    o[k] = Some(r);
                }
                done();
            });
        }
    });
    out.into_inner()
        .map_err(|_| "a batch worker panicked".to_string())?
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err("a run did not finish".into())))
        .collect()
}

/// Wilson score interval for k successes in n trials (95 %).
pub fn wilson(k: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let z = 1.959_963_984_540_054_f64;
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let den = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / den;
    let h = z * ((p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt()) / den;
    [(c - h).max(0.0), (c + h).min(1.0)]
}

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// A robot that sent no subgoal for this long at the end of its run is counted as frozen
/// (s): longer than the deployed `recovery.after_s` (2 s) and a cycle, shorter than the
/// simulator's stall window (`[success] stall_s`, 4 s in the shipped scenes), after which a
/// run where nothing moves ends.
pub const HELD_AT_END_S: f64 = 3.0;

/// The batch summary.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Method.
    pub mode: Method,
    /// First seed.
    pub seed: u64,
    /// Runs.
    pub runs: usize,
    /// Fraction of runs in which every robot grasped with clearance >= 0.
    pub success_rate: f64,
    /// 95 % Wilson interval of `success_rate`.
    pub success_rate_ci95: [f64; 2],
    /// Fraction of runs in which every robot ended in a valid grasp pose (any approach in
    /// the object's interval, not necessarily the commanded one) without a collision.
    pub any_pose_success_rate: f64,
    /// Runs in which some robot's clearance went below 0.
    pub collision_runs: usize,
    /// Runs in which some robot caused a contact (`RobotResult::robot_caused_contacts`):
    /// the collision guarantee's measure; the rest of `collision_runs` are contacts a
    /// person or another robot drove into.
    pub robot_caused_runs: usize,
    /// Runs in which some robot had an unforeseen contact
    /// (`RobotResult::unforeseen_contacts`: a person changed its motion within the robot's
    /// stopping time), counted apart from the robot-caused ones.
    pub unforeseen_runs: usize,
    /// Runs without collision in which some robot did not grasp.
    pub deadlock_runs: usize,
    /// Runs in which some robot that did not grasp had sent no subgoal for its last
    /// [`HELD_AT_END_S`] (`RobotResult::final_hold_s`): frozen for lack of a plan.
    pub held_at_end_runs: usize,
    /// Recoveries over all robots and runs (`[recovery]`): times relaxed, yields.
    pub recoveries_relaxed: u64,
    /// …
    pub recoveries_yields: u64,
    /// Runs without collision in which some robot's loop was stopped by a HAL fault (the
    /// drivers refused a command or failed): on the robot the controller would have ended.
    pub hal_fault_runs: usize,
    /// Controller ticks whose command the drivers' limits scaled down, over all robots.
    pub limited_ticks: u64,
    /// Obstacles the controllers left out for capacity, over all robots and ticks.
    pub obstacles_dropped: u64,
    /// Planner cycles over the deployed wall budget (`[solver] time_budget_ms`).
    pub planner_over_budget: usize,
    /// Robots over all runs.
    pub robot_runs: usize,
    /// Fraction of robots (over all runs) with success 1.
    pub robot_success_rate: f64,
    /// Median time to grasp over grasping robots (s).
    pub time_to_grasp_s_p50: Option<f64>,
    /// Smallest clearance over all runs and robots (m).
    pub min_clearance_m: f64,
    /// Median over runs of the run's smallest clearance (m).
    pub min_clearance_m_p50: Option<f64>,
    /// Median tool path length over grasping robots (m).
    pub ee_path_length_m_p50: Option<f64>,
    /// Median of the per-robot median planner solve time (ms).
    pub planner_solve_ms_p50: Option<f64>,
    /// Largest planner solve time (ms).
    pub planner_solve_ms_max: Option<f64>,
    /// Median controller tick time (µs).
    pub controller_step_us_p50: f64,
    /// Largest controller tick time (µs).
    pub controller_step_us_max: f64,
    /// Median |final − first| grasp angle over robots (rad).
    pub grasp_angle_change_rad_p50: Option<f64>,
    /// Runs with people in which no robot touched a person.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub person_contact_runs: Option<usize>,
    /// Runs with people in which every robot grasped at or after the last person stopped.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub grasped_after_people_stop_runs: Option<usize>,
    /// Pick and place over every robot with jobs (`None`: grasp only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pick: Option<PickSummary>,
    /// Simulated seconds over all runs.
    pub sim_time_s_total: f64,
    /// Wall seconds of the batch.
    pub wall_time_s: f64,
    /// Seeds of failed runs (first 20).
    pub failed_seeds: Vec<u64>,
}

/// Pick and place over a batch.
#[derive(Debug, Clone, Serialize)]
pub struct PickSummary {
    /// Objects to move, over all runs.
    pub objects: usize,
    /// Of them, placed within 2 cm and 0.1 rad ([`super::pick`]).
    pub placed: usize,
    /// `placed / objects`.
    pub placed_rate: f64,
    /// Objects released outside the Open phase.
    pub drops: u32,
    /// Objects on a table touched by a robot not working on them (`sim/knock.rs`).
    pub knocks: u32,
    /// Runs with a knock.
    pub runs_with_knock: usize,
    /// Contact starts of carried objects with something (`PickResult::carried_contacts`).
    pub carried_contacts: usize,
    /// Runs with one.
    pub runs_with_carried_contact: usize,
    /// Jobs that ended in a phase timeout (the task's view).
    pub timeouts: u32,
    /// Jobs whose every grasp closed on nothing.
    pub grasp_failures: u32,
    /// Grasps retried.
    pub retries: u32,
    /// Median time per placed object (s, from the previous job's end).
    pub time_per_object_s_p50: Option<f64>,
}

fn pick_summary(runs: &[RunResult]) -> Option<PickSummary> {
    let picks: Vec<&super::pick::PickResult> = runs
        .iter()
        .flat_map(|r| r.robots.iter())
        .filter_map(|r| r.pick.as_ref())
        .collect();
    if picks.is_empty() {
        return None;
    }
    let runs_with_knock = runs
        .iter()
        .filter(|r| {
            r.robots
                .iter()
                .any(|b| b.pick.as_ref().is_some_and(|p| p.knocks > 0))
        })
        .count();
    let objects = picks.iter().map(|p| p.objects).sum();
    let placed = picks.iter().map(|p| p.placed).sum();
    let mut t: Vec<f64> = picks
        .iter()
        .flat_map(|p| p.outcomes.iter())
        .filter(|o| o.1 == crate::task::JobOutcome::Placed)
        .map(|o| o.2)
        .collect();
    Some(PickSummary {
        objects,
        placed,
        placed_rate: placed as f64 / objects.max(1) as f64,
        drops: picks.iter().map(|p| p.drops).sum(),
        knocks: picks.iter().map(|p| p.knocks).sum(),
        runs_with_knock,
        carried_contacts: picks.iter().map(|p| p.carried_contacts.len()).sum(),
        runs_with_carried_contact: runs
            .iter()
            .filter(|r| {
                r.robots.iter().any(|b| {
                    b.pick
                        .as_ref()
                        .is_some_and(|p| !p.carried_contacts.is_empty())
                })
            })
            .count(),
        timeouts: picks.iter().map(|p| p.task.timeouts).sum(),
        grasp_failures: picks.iter().map(|p| p.task.grasp_failures).sum(),
        retries: picks.iter().map(|p| p.task.retries).sum(),
        time_per_object_s_p50: median(&mut t),
    })
}

/// Summarizes a batch (`wall` = the batch's wall time).
pub fn summarize(
    scenario: &str,
    mode: Method,
    seed: u64,
    runs: &[RunResult],
    wall: f64,
) -> Summary {
    let n = runs.len();
    let ok = runs.iter().filter(|r| r.success == 1).count();
    let coll = runs.iter().filter(|r| r.success == -1).count();
    let dead = runs.iter().filter(|r| r.success == -2).count();
    let fault = runs.iter().filter(|r| r.success == -3).count();
    let robots: Vec<_> = runs.iter().flat_map(|r| r.robots.iter()).collect();
    let mut ttg: Vec<f64> = robots
        .iter()
        .filter(|r| r.success == 1)
        .filter_map(|r| r.time_to_grasp_s)
        .collect();
    let mut run_min: Vec<f64> = runs
        .iter()
        .map(|r| {
            r.robots
                .iter()
                .map(|x| x.min_clearance_m)
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    let mut path: Vec<f64> = robots
        .iter()
        .filter(|r| r.success == 1)
        .map(|r| r.ee_path_length_m)
        .collect();
    let mut solve: Vec<f64> = robots
        .iter()
        .filter_map(|r| r.planner_solve_ms_p50)
        .collect();
    let mut step: Vec<f64> = robots.iter().map(|r| r.controller_step_us_p50).collect();
    let mut dang: Vec<f64> = robots
        .iter()
        .filter_map(|r| Some((r.grasp_angle_final_rad? - r.grasp_angle_first_rad?).abs()))
        .collect();
    let with_people: Vec<&RunResult> = runs.iter().filter(|r| r.people_stop_s.is_some()).collect();
    let (contact, after) = if with_people.is_empty() {
        (None, None)
    } else {
        let contact = with_people
            .iter()
            .filter(|r| r.robots.iter().any(|x| x.min_clearance_obstacles_m < 0.0))
            .count();
        let after = with_people
            .iter()
            .filter(|r| {
                let stop = r.people_stop_s.unwrap_or(0.0);
                r.success == 1
                    && r.robots
                        .iter()
                        .all(|x| x.time_to_grasp_s.is_some_and(|t| t >= stop))
            })
            .count();
        (Some(contact), Some(after))
    };
    Summary {
        scenario: scenario.into(),
        mode,
        seed,
        runs: n,
        success_rate: if n > 0 { ok as f64 / n as f64 } else { 0.0 },
        success_rate_ci95: wilson(ok, n),
        any_pose_success_rate: if n > 0 {
            runs.iter()
                .filter(|r| {
                    r.robots
                        .iter()
                        .all(|x| x.min_clearance_m >= 0.0 && x.any_pose_grasp_s.is_some())
                })
                .count() as f64
                / n as f64
        } else {
            0.0
        },
        collision_runs: coll,
        robot_caused_runs: runs
            .iter()
            .filter(|r| r.robots.iter().any(|x| x.robot_caused_contacts > 0))
            .count(),
        unforeseen_runs: runs
            .iter()
            .filter(|r| r.robots.iter().any(|x| x.unforeseen_contacts > 0))
            .count(),
        deadlock_runs: dead,
        held_at_end_runs: runs
            .iter()
            .filter(|r| {
                r.robots
                    .iter()
                    .any(|x| x.final_hold_s.is_some_and(|h| h >= HELD_AT_END_S))
            })
            .count(),
        recoveries_relaxed: robots.iter().map(|r| r.recovery.relaxed).sum(),
        recoveries_yields: robots.iter().map(|r| r.recovery.yields).sum(),
        hal_fault_runs: fault,
        limited_ticks: robots.iter().map(|r| r.controller_limited_ticks).sum(),
        obstacles_dropped: robots.iter().map(|r| r.controller_obstacles_dropped).sum(),
        planner_over_budget: robots.iter().map(|r| r.planner_over_budget).sum(),
        robot_runs: robots.len(),
        robot_success_rate: if robots.is_empty() {
            0.0
        } else {
            robots.iter().filter(|r| r.success == 1).count() as f64 / robots.len() as f64
        },
        time_to_grasp_s_p50: median(&mut ttg),
        min_clearance_m: run_min.iter().cloned().fold(f64::INFINITY, f64::min),
        min_clearance_m_p50: median(&mut run_min),
        ee_path_length_m_p50: median(&mut path),
        planner_solve_ms_p50: median(&mut solve),
        planner_solve_ms_max: robots
            .iter()
            .filter_map(|r| r.planner_solve_ms_max)
            .fold(None, |a: Option<f64>, x| Some(a.map_or(x, |a| a.max(x)))),
        controller_step_us_p50: median(&mut step).unwrap_or(0.0),
        controller_step_us_max: robots
            .iter()
            .map(|r| r.controller_step_us_max)
            .fold(0.0, f64::max),
        grasp_angle_change_rad_p50: median(&mut dang),
        person_contact_runs: contact,
        grasped_after_people_stop_runs: after,
        pick: pick_summary(runs),
        sim_time_s_total: runs.iter().map(|r| r.sim_time_s).sum(),
        wall_time_s: wall,
        failed_seeds: runs
            .iter()
            .filter(|r| r.success != 1)
            .map(|r| r.seed)
            .take(20)
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_known_values() {
        let [lo, hi] = wilson(95, 100);
        assert!(
            (lo - 0.8882).abs() < 1e-3 && (hi - 0.9785).abs() < 1e-3,
            "{lo} {hi}"
        );
        let [lo, hi] = wilson(0, 10);
        assert!(lo == 0.0 && (hi - 0.2775).abs() < 1e-3);
    }
}
