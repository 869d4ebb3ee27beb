//! What a run produces: the per-tick trace, each robot's outcome and metrics, the run's.

use super::run::Method;
use serde::Serialize;

/// One trace sample of one robot (one controller tick).
#[derive(Debug, Clone, Serialize)]
pub struct Sample {
    /// Time since start (s).
    pub t: f64,
    /// Joint positions.
    pub q: [f64; 9],
    /// Joint velocities.
    pub qd: [f64; 9],
    /// Tool-frame position.
    pub ee: [f64; 3],
    /// Tool-frame orientation [x, y, z, w].
    pub ee_quat: [f64; 4],
    /// Current subgoal position, if any.
    pub subgoal: Option<[f64; 3]>,
    /// Current subgoal orientation [x, y, z, w], if any.
    pub subgoal_quat: Option<[f64; 4]>,
    /// True clearance to the nearest thing (m).
    pub clearance: f64,
    /// The pick-and-place task's phase (`None`: no task, or every job ended).
    pub phase: Option<crate::task::Phase>,
}

/// Per-robot outcome and metrics of a run.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RobotResult {
    /// Namespace.
    pub namespace: String,
    /// 1 grasped with clearance >= 0, -1 collision, -2 not reached / deadlock, -3 stopped
    /// by a HAL fault (the real loop would have ended there).
    pub success: i32,
    /// The HAL fault that stopped the robot's loop, if any (`hal: out of range`, …).
    pub hal_fault: Option<String>,
    /// When it stopped (s).
    pub hal_fault_s: Option<f64>,
    /// First time the grasp held, as commanded: tool at the object within the position
    /// tolerance, aligned, approach inside the object's interval and within the angle
    /// tolerance of the subgoal's approach (s).
    pub time_to_grasp_s: Option<f64>,
    /// First time a valid grasp pose held, whatever the subgoal (the approach anywhere in
    /// the object's interval): a controller that ends at the object in another pose than
    /// the one it was sent counts here but not as a success (s).
    pub any_pose_grasp_s: Option<f64>,
    /// Smallest true clearance to anything (m).
    pub min_clearance_m: f64,
    /// … to tables.
    pub min_clearance_table_m: f64,
    /// … to other robots.
    pub min_clearance_robots_m: f64,
    /// … to people and static spheres.
    pub min_clearance_obstacles_m: f64,
    /// Contacts this robot caused, by the safety benchmark's rule
    /// (`rgf_controller::safety::score::onset_cause`: any contact with a table or a static
    /// sphere; with a person or another robot, when this robot's sphere came in on its own
    /// at least as fast as the other), but not a contact with a person who set off, turned
    /// or stopped within the robot's stopping time before it: that one is unforeseen. A
    /// peer robot's motion changes are not judged (its contacts are never unforeseen).
    pub robot_caused_contacts: u64,
    /// Contacts robot-caused but for a person's motion change within the robot's stopping
    /// time (the safety benchmark's *unforeseen* class), reported apart.
    pub unforeseen_contacts: u64,
    /// The first contacts at their first sample (when, which sphere, with what, class,
    /// speeds, the person's last motion change): at most 20 per robot.
    pub contact_onsets: Vec<super::score::ContactOnset>,
    /// Tool-frame path length (m).
    pub ee_path_length_m: f64,
    /// Base path length (m).
    pub base_path_length_m: f64,
    /// Final tool-to-grasp-point distance (m).
    pub final_position_error_m: f64,
    /// Final angle between the tool's approach axis and the candidate's (rad).
    pub final_tool_angle_rad: f64,
    /// Planner cycles run.
    pub planner_cycles: usize,
    /// Cycles without a solution (nothing sent, or a recovery subgoal).
    pub planner_failures: usize,
    /// A robot that did not grasp (and had no fault): how long before the end of the run
    /// its planner last sent a subgoal (s) — how long it had been holding for lack of a
    /// plan. `None` for the others.
    pub final_hold_s: Option<f64>,
    /// Recoveries (`[recovery]` of `planner.toml`): times relaxed, yields, cycles spent.
    pub recovery: crate::recovery::RecoveryStats,
    /// Planner solve wall time, median (ms).
    pub planner_solve_ms_p50: Option<f64>,
    /// … 95th percentile (ms).
    pub planner_solve_ms_p95: Option<f64>,
    /// … max (ms).
    pub planner_solve_ms_max: Option<f64>,
    /// Inputs the controller rejected.
    pub controller_rejected_inputs: u64,
    /// Fabric steps that failed (answered with a deceleration).
    pub controller_step_errors: u64,
    /// Ticks the drivers' velocity limits scaled the command down.
    pub controller_limited_ticks: u64,
    /// Obstacles left out of the fabric's set for capacity, summed over ticks.
    pub controller_obstacles_dropped: u64,
    /// Ticks held for stale perception.
    pub controller_perception_stale_ticks: u64,
    /// Planner cycles whose solve took longer than the deployed `time_budget_ms` (the
    /// simulator does not stop a solve at it, the node would).
    pub planner_over_budget: usize,
    /// Inputs the planner cycle refused (none expected: the world's messages are valid).
    pub planner_rejected_inputs: usize,
    /// The last planner error, if any cycle failed.
    pub planner_last_error: Option<String>,
    /// Controller tick wall time (fabric step + input checks), median (µs).
    pub controller_step_us_p50: f64,
    /// … max (µs).
    pub controller_step_us_max: f64,
    /// Approach angle of the subgoal w.r.t. the candidate at the first subgoal (rad).
    pub grasp_angle_first_rad: Option<f64>,
    /// … at the end (rad).
    pub grasp_angle_final_rad: Option<f64>,
    /// Total variation of the approach angle over the run (rad).
    pub grasp_angle_variation_rad: f64,
    /// (t, angle) at every planner cycle (rad); empty in batch results.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub grasp_angle_series: Vec<(f64, f64)>,
    /// Pick and place: its objects placed, drops, the task's outcomes (`None`: grasp only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pick: Option<super::pick::PickResult>,
}

/// Everything a run produced.
#[derive(Debug, Clone, Serialize)]
pub struct RunResult {
    /// Scenario name.
    pub scenario: String,
    /// Method.
    pub mode: Method,
    /// Seed.
    pub seed: u64,
    /// 1 if every robot grasped, -1 if any collided, -3 if any was stopped by a HAL fault
    /// (and none collided), -2 otherwise.
    pub success: i32,
    /// Simulated time (s).
    pub sim_time_s: f64,
    /// Wall time (s).
    pub wall_time_s: f64,
    /// When the last person stopped (s), if any person.
    pub people_stop_s: Option<f64>,
    /// Per robot.
    pub robots: Vec<RobotResult>,
    /// Per-robot trace (not serialized).
    #[serde(skip)]
    pub trace: Vec<Vec<Sample>>,
    /// People positions [x, y] per robot-trace sample time (not serialized).
    #[serde(skip)]
    pub people_trace: Vec<Vec<[f64; 2]>>,
}

/// A condition that must hold for `hold_s` without a break; `at` is when it began to hold
/// that long (s), and once set it stays.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Hold {
    since: Option<f64>,
    pub(crate) at: Option<f64>,
}

impl Hold {
    pub(crate) fn update(&mut self, ok: bool, t: f64, hold_s: f64) {
        if self.at.is_some() {
            return;
        }
        if ok {
            let since = *self.since.get_or_insert(t);
            if t - since >= hold_s - 1e-9 {
                self.at = Some(since);
            }
        } else {
            self.since = None;
        }
    }
}

pub(crate) fn percentile(v: &[f64], p: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let k = ((s.len() - 1) as f64 * p).round() as usize;
    Some(s[k])
}
