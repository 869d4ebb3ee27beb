//! The pick-and-place task: per object, the phases from approach to retreat, each a goal
//! for the same grasp NLP, with the gripper commands between them.
//!
//! ```text
//!            ┌──────────── retry (grasp_retries) ◀──────────┐
//!            ▼                                              │ closed on nothing / timeout
//!  Approach ──▶ Grasp ──▶ Close ──▶ Lift ──▶ Carry ──▶ Place ──▶ Open ──▶ Retreat ──▶ next job
//!  pregrasp    grasp      hand       up        preplace:  place     hand      back off
//!  (open)      pose       closes,    lift_m    back and   pose      opens     and up
//!                         held?                up
//! ```
//!
//! After the last job the tool goes Home, to where it was at the start (clearing the
//! shared space for the other robots).
//!
//! Conventions: the tool approaches along its own z axis (the NLP's approach constraint is
//! on z_ee, `planner-offboard/src/nlp.rs`); "back" is −z_tool. A job's grasp and place are
//! [`GraspCandidate`]s (a place is a grasp of the empty spot: its own interval about the
//! place axis). What the planner plans toward each phase ([`Goal`]):
//!
//! | phase | NLP candidate | subgoal sent = plan's tool pose … | done when |
//! |---|---|---|---|
//! | Approach | the grasp | backed off `pregrasp_m` along −z_tool | tool at the subgoal |
//! | Grasp | the grasp | as planned | tool at the subgoal |
//! | Close | — (holds the grasp subgoal) | as last sent | the hand reports held |
//! | Lift | — (no plan) | the grasp subgoal raised `lift_m`, straight up | tool at the subgoal |
//! | Carry | the place raised `lift_m` | backed off `pregrasp_m` along −z_tool (the preplace) | tool at the subgoal |
//! | Place | the place | as planned | tool at the subgoal |
//! | Open | — (holds) | as last sent | the hand is open and holds nothing |
//! | Retreat | the place raised `lift_m` | backed off `pregrasp_m` along −z_tool | tool at the subgoal |
//! | Home (after the last job) | the start tool pose, approach within 0.3 rad | as planned | tool at the subgoal (or its timeout) |
//!
//! Why the place is approached from a preplace and left up and back: carried straight to
//! above the place, the hand passed over the objects already set down beside it with a few
//! centimetres to spare, where the fabric's barrier and the governor's margin pinned it
//! until the phase timed out; going back to the next object at the place's height, the arm
//! caught on the table's corner. The preplace mirrors the pregrasp: the hand comes in along
//! its approach axis, from the side the robot stands on (docs/pick-and-place.md has the
//! figures before and after).
//!
//! Why the lift is not planned: the hand has just come down along its approach axis to
//! the object, so straight up from it is clear, and a plan re-places the whole body — with
//! a person walking near, whose protective sphere the NLP keeps the base out of, it drove
//! the base around the table with the object in the hand until the carry timed out.
//!
//! "At the subgoal": tool within `reach_m` of the subgoal position and its x (aligned) and z
//! (approach) axes each within `reach_rad` of the subgoal's. Failures are explicit ([`JobOutcome`]): a phase past
//! `phase_timeout_s` (not counting up to another `phase_timeout_s` spent waiting by design:
//! for a moving obstacle, the planner's speed-and-separation hold, or for a peer with
//! priority); the hand closing on nothing (retried `grasp_retries` times from the
//! approach, with the hand opened first); the held object lost after Close (dropped: the task
//! stops there, `stopped_dropped`, no open, no next job — a person looks; a hand not heard
//! from is not a drop). A failed job is counted and the next one starts — except when it
//! fails with the object still in the hand (Lift, Carry or Place timed out): opening would
//! drop it, so the task stops there, holding it (`stopped_holding`). Plain data, no I/O: the node and `rgf-sim` run this same code, through [`drive::TaskDriver`].

use crate::problem::AxisName;
use crate::receding::{Approach, GraspCandidate};
use nalgebra::{Matrix3, Vector3};
use rgf_hal::{GripperCommand, GripperState};
use serde::{Deserialize, Serialize};

pub mod drive;
#[cfg(test)]
mod tests;

/// `[task]` of `planner.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    /// Standoff of the pregrasp, the preplace and the retreat along −z_tool, m. (0, 0.5].
    pub pregrasp_m: f64,
    /// Height the object is lifted and carried at above its grasp / place, and the hand
    /// retreats to above the place, m. (0, 0.5].
    pub lift_m: f64,
    /// A subgoal is reached with the tool this close, m. (0, 0.1].
    pub reach_m: f64,
    /// … and its x (aligned) and z (approach) axes each this close to the subgoal's, rad.
    /// (0, 0.5].
    pub reach_rad: f64,
    /// Grip effort, fraction of the rated effort. (0, 1].
    pub close_effort: f64,
    /// Longest time in one phase, s. (0, 600].
    pub phase_timeout_s: f64,
    /// Grasps retried after the hand closed on nothing (or a grasp phase timed out). 0..=5.
    pub grasp_retries: u32,
}

impl TaskConfig {
    /// Every problem, added to `e`, each naming its field.
    pub fn check(&self, e: &mut rgf_controller::config::FileErrors<'_>) {
        e.range(self.pregrasp_m, (0.0, true, 0.5), "task.pregrasp_m", "m");
        e.range(self.lift_m, (0.0, true, 0.5), "task.lift_m", "m");
        e.range(self.reach_m, (0.0, true, 0.1), "task.reach_m", "m");
        e.range(self.reach_rad, (0.0, true, 0.5), "task.reach_rad", "rad");
        e.range(self.close_effort, (0.0, true, 1.0), "task.close_effort", "");
        e.range(
            self.phase_timeout_s,
            (0.0, true, 600.0),
            "task.phase_timeout_s",
            "s",
        );
        e.check(
            self.grasp_retries <= 5,
            "task.grasp_retries",
            format!("{} must be in 0..=5", self.grasp_retries),
        );
    }
}

/// One object to move: where it is grasped and where it goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Job {
    /// The object's index (the caller's).
    pub object: usize,
    /// How it may be grasped.
    pub grasp: GraspCandidate,
    /// Where it goes: the tool's pose over the place spot, with its own interval.
    pub place: GraspCandidate,
}

/// The phases of one job.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// To the pregrasp, hand open.
    Approach,
    /// Along the approach axis to the grasp.
    Grasp,
    /// The hand closes.
    Close,
    /// Up.
    Lift,
    /// To the preplace: above the place spot, backed off along the approach axis.
    Carry,
    /// Down onto it.
    Place,
    /// The hand opens.
    Open,
    /// Back off and up.
    Retreat,
    /// After the last job: the tool back to where it was at the start, clearing the shared
    /// space for the others (done when reached, or at its timeout).
    Home,
}

/// How a job ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JobOutcome {
    /// Placed and retreated.
    Placed,
    /// A phase took longer than `phase_timeout_s` (and no retry was left).
    Timeout(Phase),
    /// The hand closed on nothing on every try.
    GraspFailed,
    /// The held object was lost between Close and Open.
    Dropped(Phase),
}

/// How the subgoal sent is made from the plan's tool pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Offset {
    /// As planned.
    None,
    /// Backed off this far along −z_tool (m).
    Back(f64),
}

/// What the planner plans toward this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Goal {
    /// Plan toward `candidate`; send its tool pose moved by `offset`.
    Plan {
        /// The NLP's candidate.
        candidate: GraspCandidate,
        /// Applied to the plan's tool pose.
        offset: Offset,
    },
    /// Keep sending the last subgoal (the hand is working).
    Hold,
    /// Send this subgoal (position, rotation), unplanned: the lift.
    Straight(Vector3<f64>, Matrix3<f64>),
    /// Every job has ended: send nothing.
    Finished,
}

/// What the task sees each cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Tool position (world, m), measured.
    pub tool_position: Vector3<f64>,
    /// Tool rotation, measured.
    pub tool_rotation: Matrix3<f64>,
    /// The hand, as the controller last read it (`None`: nothing heard yet, or its driver
    /// faulted).
    pub gripper: Option<GripperState>,
    /// The robot waits by design (a person walking near, a peer with priority near:
    /// [`crate::cycle::PlannerCycle::waiting`]), so the phase clock stops.
    pub waiting: bool,
}

/// Counters of the task.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct TaskStats {
    /// Jobs placed.
    pub placed: u32,
    /// Jobs failed, by cause.
    pub timeouts: u32,
    /// Jobs whose every grasp closed on nothing.
    pub grasp_failures: u32,
    /// Jobs whose object was lost after Close.
    pub drops: u32,
    /// Grasps retried.
    pub retries: u32,
    /// The task ended early holding its object (a phase with the object in the hand
    /// timed out: the hand is not opened in mid-air).
    pub stopped_holding: bool,
    /// The task ended early because the held object was lost (nothing opened, no next
    /// job started).
    pub stopped_dropped: bool,
    /// The tool got home after the last job.
    pub home_reached: bool,
}

/// The task: its jobs in order, the current one's phase.
#[derive(Debug, Clone)]
pub struct Task {
    cfg: TaskConfig,
    jobs: Vec<Job>,
    current: usize,
    phase: Phase,
    since_s: f64,
    /// Time the current phase's clock was paused for waiting.
    waited_s: f64,
    last_s: f64,
    tries: u32,
    /// The last subgoal sent (position, rotation).
    target: Option<(Vector3<f64>, Matrix3<f64>)>,
    /// The lift's subgoal: the grasp's, raised `lift_m` (set when the grasp is reached).
    lift: Option<(Vector3<f64>, Matrix3<f64>)>,
    /// The tool's pose at the first observation: where it goes after the last job.
    home: Option<(Vector3<f64>, Matrix3<f64>)>,
    /// A gripper command not yet taken by the caller.
    gripper_out: Option<GripperCommand>,
    /// The tool position at the last observation.
    tool: Option<Vector3<f64>>,
    /// Where the last object was set down.
    released: Option<[f64; 3]>,
    outcomes: Vec<(usize, JobOutcome, f64)>,
    started_s: f64,
    /// Counters.
    pub stats: TaskStats,
}

const OPEN_AT: f64 = 0.05;
/// The hand is near an object while the tool is within this many `pregrasp_m` of it: near
/// enough that its spheres may come within the fabric's and governor's reach of it.
const NEAR_PREGRASPS: f64 = 2.0;
/// The home pose's approach may tilt this much about its aligned axis (rad).
const HOME_SLACK_RAD: f64 = 0.3;

impl Task {
    /// A task over `jobs` (in order), starting at `now_s` with the hand opening.
    pub fn new(cfg: TaskConfig, jobs: Vec<Job>, now_s: f64) -> Self {
        Self {
            cfg,
            jobs,
            current: 0,
            phase: Phase::Approach,
            since_s: now_s,
            waited_s: 0.0,
            last_s: now_s,
            tries: 0,
            target: None,
            lift: None,
            home: None,
            gripper_out: Some(open()),
            tool: None,
            released: None,
            outcomes: Vec::new(),
            started_s: now_s,
            stats: TaskStats::default(),
        }
    }

    /// The current job's index in the jobs given, and its phase (`None`: all ended).
    /// While going home after the last job: `(jobs.len(), Phase::Home)`.
    pub fn current(&self) -> Option<(usize, Phase)> {
        (self.current < self.jobs.len() || self.phase == Phase::Home)
            .then_some((self.current, self.phase))
    }

    /// How many jobs it was given.
    pub fn jobs_len(&self) -> usize {
        self.jobs.len()
    }

    /// Every ended job: (object, outcome, seconds it took).
    pub fn outcomes(&self) -> &[(usize, JobOutcome, f64)] {
        &self.outcomes
    }

    /// The gripper command to send now, once (then `None` until the next phase needs one).
    pub fn take_gripper_command(&mut self) -> Option<GripperCommand> {
        self.gripper_out.take()
    }

    /// Nothing can be observed at `now_s` (no fresh joint state: the controller holds):
    /// the phase clock stops, for as long as it lasts.
    pub fn blind(&mut self, now_s: f64) {
        self.since_s += (now_s - self.last_s).max(0.0);
        self.last_s = now_s;
    }

    /// Advances the phase from what is observed at `now_s`.
    pub fn update(&mut self, now_s: f64, obs: &Observation) {
        self.home
            .get_or_insert((obs.tool_position, obs.tool_rotation));
        self.tool = Some(obs.tool_position);
        if self.current().is_none() {
            return;
        }
        // Waiting pauses the phase clock, for at most another `phase_timeout_s`.
        if obs.waiting && self.waited_s < self.cfg.phase_timeout_s {
            let dt = (now_s - self.last_s).min(self.cfg.phase_timeout_s - self.waited_s);
            self.since_s += dt;
            self.waited_s += dt;
        }
        self.last_s = now_s;
        let held = obs.gripper.is_some_and(|g| g.held);
        let g = obs.gripper;
        // A hand not heard from (or faulted) is not a drop: it holds, and the phase times
        // out into stopping holding if it stays unheard.
        let lost = obs.gripper.is_some_and(|g| !g.held);
        if matches!(self.phase, Phase::Lift | Phase::Carry | Phase::Place) && lost {
            return self.end_job(now_s, JobOutcome::Dropped(self.phase));
        }
        let timed_out = now_s - self.since_s > self.cfg.phase_timeout_s;
        let reached = self.reached(obs);
        match self.phase {
            Phase::Approach | Phase::Grasp if timed_out => self.retry_or(now_s, self.phase),
            Phase::Approach if reached => self.enter(now_s, Phase::Grasp),
            Phase::Grasp if reached => {
                self.lift = self
                    .target
                    .map(|(p, r)| (p + Vector3::z() * self.cfg.lift_m, r));
                self.gripper_out = Some(GripperCommand {
                    position: 1.0,
                    max_effort: self.cfg.close_effort,
                });
                self.enter(now_s, Phase::Close);
            }
            Phase::Close if held => self.enter(now_s, Phase::Lift),
            // The closing goal finished without holding: nothing between the fingers.
            Phase::Close if g.is_some_and(|g| !g.moving && g.target > 0.5) || timed_out => {
                self.retry_or(now_s, Phase::Close)
            }
            Phase::Lift if reached => self.enter(now_s, Phase::Carry),
            Phase::Carry if reached => self.enter(now_s, Phase::Place),
            Phase::Place if reached => {
                self.gripper_out = Some(open());
                self.enter(now_s, Phase::Open);
            }
            Phase::Open if g.is_some_and(|g| !g.held && !g.moving && g.position < OPEN_AT) => {
                self.released = self.jobs.get(self.current).map(|j| j.place.position);
                self.enter(now_s, Phase::Retreat)
            }
            Phase::Retreat if reached => self.end_job(now_s, JobOutcome::Placed),
            Phase::Home if reached || timed_out => {
                self.stats.home_reached = reached;
                self.enter(now_s, Phase::Approach);
            }
            p if timed_out => self.end_job(now_s, JobOutcome::Timeout(p)),
            _ => {}
        }
    }

    /// What to plan toward this cycle.
    pub fn goal(&self) -> Goal {
        if let (Phase::Home, Some((p, r))) = (self.phase, self.home) {
            let candidate = GraspCandidate {
                position: p.into(),
                orientation: rgf_controller::quat::from_rotation(&r),
                approach: Some(Approach {
                    angle: [0.0, HOME_SLACK_RAD],
                    align_axis: AxisName::X,
                    approach_axis: AxisName::Z,
                }),
            };
            return Goal::Plan {
                candidate,
                offset: Offset::None,
            };
        }
        let Some(job) = self.jobs.get(self.current) else {
            return Goal::Finished;
        };
        let back = Offset::Back(self.cfg.pregrasp_m);
        let up = |c: &GraspCandidate| {
            let mut c = *c;
            c.position[2] += self.cfg.lift_m;
            c
        };
        let plan = |candidate, offset| Goal::Plan { candidate, offset };
        match self.phase {
            Phase::Approach => plan(job.grasp, back),
            Phase::Grasp => plan(job.grasp, Offset::None),
            Phase::Close | Phase::Open => Goal::Hold,
            // Never without a grasp reached (its subgoal is the lift's origin).
            Phase::Lift => self.lift.map_or(Goal::Hold, |(p, r)| Goal::Straight(p, r)),
            Phase::Carry => plan(up(&job.place), back),
            Phase::Place => plan(job.place, Offset::None),
            Phase::Retreat => plan(up(&job.place), back),
            Phase::Home => Goal::Finished,
        }
    }

    /// Where the hand may touch this cycle (`rgf_controller::fabrics::touch`): the job's
    /// grasp point from Grasp to Close (the object it closes on), its place from Place to
    /// Retreat (the object it sets down and backs away from, up and back). Approaching the
    /// next object, the one last set down while the hand is still near it (it leaves it),
    /// else the job's grasp point once the hand is near it (within `NEAR_PREGRASPS` ×
    /// `pregrasp_m` of the tool): the hand beside an object it works on is not held off it
    /// by the fabric's barrier and the governor's margin (held off the one it left, it was
    /// pinned beside it until the next job timed out). Nowhere while lifting and carrying
    /// (the object is in the hand, not on a table), nor going home: with no job left there
    /// is nothing to win by passing close, and the way home may sweep across the last
    /// object set down (pick-place-swap: a knock in 5 of 100 runs with the touch there).
    pub fn touch(&self) -> Option<[f64; 3]> {
        let near = |p: [f64; 3]| {
            self.tool.is_some_and(|t| {
                (t - Vector3::from(p)).norm() < NEAR_PREGRASPS * self.cfg.pregrasp_m
            })
        };
        let leaving = self.released.filter(|&p| near(p));
        let job = self.jobs.get(self.current);
        match self.phase {
            Phase::Grasp | Phase::Close => job.map(|j| j.grasp.position),
            Phase::Place | Phase::Open | Phase::Retreat => job.map(|j| j.place.position),
            Phase::Approach => {
                leaving.or_else(|| job.map(|j| j.grasp.position).filter(|&p| near(p)))
            }
            Phase::Lift | Phase::Carry | Phase::Home => None,
        }
    }

    /// The subgoal for a plan's tool pose under `offset`; remembered as the target that
    /// "reached" is judged against.
    pub fn subgoal(
        &mut self,
        offset: Offset,
        position: &Vector3<f64>,
        rotation: &Matrix3<f64>,
    ) -> Vector3<f64> {
        let p = match offset {
            Offset::None => *position,
            Offset::Back(d) => position - rotation.column(2) * d,
        };
        self.target = Some((p, *rotation));
        p
    }

    /// What is sent now reaches no phase (a recovery's back-off): forget the target.
    pub fn forget_target(&mut self) {
        self.target = None;
    }

    fn reached(&self, obs: &Observation) -> bool {
        let Some((p, r)) = self.target else {
            return false;
        };
        let t = &obs.tool_rotation;
        let angle = |k: usize| t.column(k).dot(&r.column(k)).clamp(-1.0, 1.0).acos();
        (obs.tool_position - p).norm() <= self.cfg.reach_m
            && angle(0) <= self.cfg.reach_rad
            && angle(2) <= self.cfg.reach_rad
    }

    fn enter(&mut self, now_s: f64, phase: Phase) {
        self.phase = phase;
        self.since_s = now_s;
        self.waited_s = 0.0;
        self.target = if phase == Phase::Lift {
            self.lift
        } else {
            None
        };
    }

    /// After a failed grasp (in `phase`): open and approach again, or fail the job.
    fn retry_or(&mut self, now_s: f64, phase: Phase) {
        if self.tries < self.cfg.grasp_retries {
            self.tries += 1;
            self.stats.retries += 1;
            self.gripper_out = Some(open());
            self.enter(now_s, Phase::Approach);
        } else if phase == Phase::Close {
            self.end_job(now_s, JobOutcome::GraspFailed);
        } else {
            self.end_job(now_s, JobOutcome::Timeout(phase));
        }
    }

    fn end_job(&mut self, now_s: f64, outcome: JobOutcome) {
        let s = &mut self.stats;
        match outcome {
            JobOutcome::Placed => s.placed += 1,
            JobOutcome::Timeout(_) => s.timeouts += 1,
            JobOutcome::GraspFailed => s.grasp_failures += 1,
            JobOutcome::Dropped(_) => s.drops += 1,
        }
        let object = self.jobs[self.current].object;
        self.outcomes
            .push((object, outcome, now_s - self.started_s));
        self.started_s = now_s;
        self.tries = 0;
        if let JobOutcome::Timeout(Phase::Lift | Phase::Carry | Phase::Place) = outcome {
            // It cannot go on with the object in the hand, and opening would drop it: the
            // task ends here, holding it, for a person to decide.
            s.stopped_holding = true;
            self.current = self.jobs.len();
            return;
        }
        if let JobOutcome::Dropped(_) = outcome {
            // The object fell: the task ends here (no open in mid-air, no next job on its
            // own) for a person to look.
            s.stopped_dropped = true;
            self.current = self.jobs.len();
            return;
        }
        self.current += 1;
        // A failed job may leave the hand closed: the next starts with it opening (a placed
        // one has opened already).
        if outcome != JobOutcome::Placed {
            self.gripper_out = Some(open());
        }
        let next = if self.current == self.jobs.len() {
            Phase::Home
        } else {
            Phase::Approach
        };
        self.enter(now_s, next);
    }
}

fn open() -> GripperCommand {
    GripperCommand {
        position: 0.0,
        max_effort: 0.5,
    }
}
