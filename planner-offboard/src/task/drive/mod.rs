//! The task as a planner cycle runs it: the same code in the ROS 2 node and in `rgf-sim`.
//!
//! ```text
//! rgf_msgs/PickPlaceTask ──jobs_from_msg──▶ TaskDriver ◀── gripper_observed ── rgf_msgs/GripperState
//!                                              │ begin(now, tool, waiting)
//!              ┌───────────────────────────────┼─────────────────────────────┐
//!              ▼                               ▼                             ▼
//!       Step::Plan(candidate)           Step::Hold(subgoal)            Step::Finished
//!   PlannerCycle::step(candidate)       last or lift, fresh            nothing sent
//!   plan → planned(pose) ─┐
//!   recovery → recovered ─┴─▶ rgf_msgs/Subgoal;  gripper_command() ─▶ rgf_msgs/GripperCommand
//!                                               state_msg() ─▶ rgf_msgs/TaskState
//! ```
//!
//! The driver owns what the task needs between cycles beyond its phases: the last subgoal
//! (re-sent while the hand works), the gripper command sequence numbers (strictly
//! increasing, as the controller's bridge requires: they start where the caller says, the
//! node at its start time in µs like its subgoals), and the object names for the state.

use super::{Goal, Job, Observation, Offset, Phase, Task, TaskConfig};
use crate::cycle::{candidate_from_msg, InputError};
use crate::receding::GraspCandidate;
use crate::recovery::Behaviour;
use nalgebra::{Matrix3, Vector3};
use rgf_hal::{GripperCommand, GripperState, Time};
use rgf_ros::msgs::builtin;
use rgf_ros::msgs::rgf::{
    GripperCommand as GripperCommandMsg, GripperState as GripperStateMsg, PickPlaceTask,
    TaskState as TaskStateMsg,
};
use rgf_ros::msgs::std_msgs::Header;

/// Most jobs in one `rgf_msgs/PickPlaceTask`.
pub const MAX_JOBS: usize = 16;

/// Why a `rgf_msgs/PickPlaceTask` was refused (none of it is used).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TaskInputError {
    /// No jobs.
    #[error("task {seq}: no jobs")]
    Empty {
        /// The task's seq.
        seq: u64,
    },
    /// More than [`MAX_JOBS`].
    #[error("task {seq}: {n} jobs, at most {MAX_JOBS}")]
    TooMany {
        /// The task's seq.
        seq: u64,
        /// Jobs given.
        n: usize,
    },
    /// A grasp or place the planner's candidate checks refuse.
    #[error("task {seq}: job {job} {which}: {why}")]
    Job {
        /// The task's seq.
        seq: u64,
        /// Its index.
        job: usize,
        /// `grasp` or `place`.
        which: &'static str,
        /// Why.
        why: InputError,
    },
    /// Its seq is not above the last task taken.
    #[error("task {seq}: not above the last task taken ({last})")]
    OutOfOrder {
        /// The task's seq.
        seq: u64,
        /// The last taken.
        last: u64,
    },
    /// Another task is moving an object.
    #[error("task {seq}: task {running} is running (job {job}, {phase})")]
    Busy {
        /// The task's seq.
        seq: u64,
        /// The running task's seq.
        running: u64,
        /// Its job.
        job: usize,
        /// Its phase.
        phase: &'static str,
    },
    /// The planner config has no `[task]`.
    #[error("task {seq}: the planner config has no [task]")]
    NotConfigured {
        /// The task's seq.
        seq: u64,
    },
    /// The hand holds an object (heard held, or the last task stopped holding it and the
    /// hand is not heard): a new task would open it in mid-air. A person takes the object
    /// out (and opens the hand) first.
    #[error("task {seq}: the hand holds an object; take it out and open the hand first")]
    Holding {
        /// The task's seq.
        seq: u64,
    },
}

/// The jobs of a task message (a job's `object` is its index in the message) and their
/// object names.
pub fn jobs_from_msg(m: &PickPlaceTask) -> Result<(Vec<Job>, Vec<String>), TaskInputError> {
    let seq = m.seq;
    if m.jobs.is_empty() {
        return Err(TaskInputError::Empty { seq });
    }
    if m.jobs.len() > MAX_JOBS {
        let n = m.jobs.len();
        return Err(TaskInputError::TooMany { seq, n });
    }
    let mut jobs = Vec::with_capacity(m.jobs.len());
    for (k, j) in m.jobs.iter().enumerate() {
        let check = |c, which| {
            candidate_from_msg(c).map_err(|why| TaskInputError::Job {
                seq,
                job: k,
                which,
                why,
            })
        };
        jobs.push(Job {
            object: k,
            grasp: check(&j.grasp, "grasp")?,
            place: check(&j.place, "place")?,
        });
    }
    let names = m.jobs.iter().map(|j| j.grasp.object.clone()).collect();
    Ok((jobs, names))
}

/// A task message for `current` (the task taken last, if any), with the hand as last heard
/// (`held`: `None` when not heard): taken (`Ok(true)`: a new driver, its gripper commands
/// numbered on from the last task's, or from `gripper_seq0`), a resend of the current one
/// ignored (`Ok(false)`), or refused — while another task runs, while the hand holds an
/// object (a task starts by opening it), with a seq not above the last, a bad job, or no
/// `[task]` (`cfg`).
pub fn take_task(
    current: &mut Option<TaskDriver>,
    cfg: Option<TaskConfig>,
    m: &PickPlaceTask,
    now_s: f64,
    gripper_seq0: u64,
    held: Option<bool>,
) -> Result<bool, TaskInputError> {
    let seq = m.seq;
    let Some(cfg) = cfg else {
        return Err(TaskInputError::NotConfigured { seq });
    };
    if let Some(d) = current.as_ref() {
        let last = d.task_seq();
        if seq == last {
            return Ok(false);
        }
        if let Some((job, phase)) = d.task.current() {
            let phase = phase_name(phase);
            return Err(TaskInputError::Busy {
                seq,
                running: last,
                job,
                phase,
            });
        }
        if seq < last {
            return Err(TaskInputError::OutOfOrder { seq, last });
        }
    }
    let stopped_holding = current
        .as_ref()
        .is_some_and(|d| d.task.stats.stopped_holding);
    if held == Some(true) || (held.is_none() && stopped_holding) {
        return Err(TaskInputError::Holding { seq });
    }
    let jobs = jobs_from_msg(m)?;
    let first = current.as_ref().map_or(gripper_seq0, |d| d.gripper_seq());
    *current = Some(TaskDriver::new(cfg, jobs, seq, now_s, first));
    Ok(true)
}

/// The hand as the task sees it from the controller's `rgf_msgs/GripperState`: `None` when
/// the driver faulted (what it held counts as dropped by the controller; the task treats
/// an unheard hand as holding, and its phase times out) or a value is not finite or out
/// of [0, 1].
pub fn gripper_observed(m: &GripperStateMsg) -> Option<GripperState> {
    let unit = |v: f64| (0.0..=1.0).contains(&v);
    if m.fault || !unit(m.position) || !unit(m.target) {
        return None;
    }
    Some(GripperState {
        position: m.position,
        target: m.target,
        moving: m.moving,
        held: m.held,
        stamp: Time::ZERO,
    })
}

/// The phase's name on the wire (`rgf_msgs/TaskState.phase`).
pub fn phase_name(p: Phase) -> &'static str {
    match p {
        Phase::Approach => "approach",
        Phase::Grasp => "grasp",
        Phase::Close => "close",
        Phase::Lift => "lift",
        Phase::Carry => "carry",
        Phase::Place => "place",
        Phase::Open => "open",
        Phase::Retreat => "retreat",
        Phase::Home => "home",
    }
}

/// What the cycle does for the task this time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// Plan toward this candidate, then send [`TaskDriver::planned`] (or, for a recovery,
    /// [`TaskDriver::recovered`]).
    Plan(GraspCandidate),
    /// Send this subgoal, fresh, unplanned: the last one again while the hand works, the
    /// lift's straight up from the grasp (`None`: nothing was sent yet).
    Hold(Option<(Vector3<f64>, Matrix3<f64>)>),
    /// Every job has ended: send nothing.
    Finished,
}

/// One robot's task between cycles.
#[derive(Debug, Clone)]
pub struct TaskDriver {
    /// The phases.
    pub task: Task,
    names: Vec<String>,
    task_seq: u64,
    gripper_seq: u64,
    offset: Offset,
    last_subgoal: Option<(Vector3<f64>, Matrix3<f64>)>,
    held: bool,
    sent: Option<Sent>,
}

/// The last gripper command sent.
#[derive(Debug, Clone, Copy)]
struct Sent {
    command: GripperCommand,
    seq: u64,
    at_s: f64,
    /// The job and phase that gave it.
    given_in: Option<(usize, Phase)>,
}

/// A gripper command the loop has not accepted (the heard `gripper_state.last_seq` is
/// below its seq) is sent again, with a fresh seq, this long after the last try (s): the
/// loop refuses commands while halted, paused or stopping, and a lost one is never
/// carried out.
pub const GRIPPER_RESEND_S: f64 = 1.0;

impl TaskDriver {
    /// Task `task_seq` over `jobs` (named `names`), starting at `now_s`; its gripper
    /// commands are numbered from `gripper_seq + 1`.
    pub fn new(
        cfg: TaskConfig,
        (jobs, names): (Vec<Job>, Vec<String>),
        task_seq: u64,
        now_s: f64,
        gripper_seq: u64,
    ) -> Self {
        Self {
            task: Task::new(cfg, jobs, now_s),
            names,
            task_seq,
            gripper_seq,
            offset: Offset::None,
            last_subgoal: None,
            held: false,
            sent: None,
        }
    }

    /// Whether a job (or the way home) is still under way.
    pub fn running(&self) -> bool {
        self.task.current().is_some()
    }

    /// The seq of this task's message.
    pub fn task_seq(&self) -> u64 {
        self.task_seq
    }

    /// The last gripper command's seq.
    pub fn gripper_seq(&self) -> u64 {
        self.gripper_seq
    }

    /// The start of a cycle at `now_s`: the task advances from what is observed, and says
    /// what to plan toward.
    pub fn begin(&mut self, now_s: f64, obs: &Observation) -> Step {
        self.held = obs.gripper.is_some_and(|g| g.held);
        self.task.update(now_s, obs);
        match self.task.goal() {
            Goal::Finished => Step::Finished,
            Goal::Hold => Step::Hold(self.last_subgoal),
            Goal::Straight(p, r) => {
                self.last_subgoal = Some((p, r));
                Step::Hold(self.last_subgoal)
            }
            Goal::Plan { candidate, offset } => {
                self.offset = offset;
                Step::Plan(candidate)
            }
        }
    }

    /// The gripper command to send at `now_s`, as the controller's message: the one the task
    /// gives now, or — while the phase that gave the last one lasts — that one again with a
    /// fresh seq, when the loop has not accepted it (`heard_seq`, the heard
    /// `gripper_state.last_seq`, below its seq; `None`: not heard, nothing resent) for
    /// [`GRIPPER_RESEND_S`].
    pub fn gripper_command(
        &mut self,
        stamp: builtin::Time,
        now_s: f64,
        heard_seq: Option<u64>,
    ) -> Option<GripperCommandMsg> {
        let phase = self.task.current();
        let c = match self.task.take_gripper_command() {
            Some(c) => c,
            None => {
                let last = self.sent?;
                let unaccepted = heard_seq.is_some_and(|s| s < last.seq);
                let due = now_s - last.at_s >= GRIPPER_RESEND_S;
                if !(unaccepted && due && last.given_in == phase) {
                    return None;
                }
                last.command
            }
        };
        self.gripper_seq += 1;
        self.sent = Some(Sent {
            command: c,
            seq: self.gripper_seq,
            at_s: now_s,
            given_in: phase,
        });
        Some(GripperCommandMsg {
            header: Header::new(stamp, ""),
            seq: self.gripper_seq,
            position: c.position,
            max_effort: c.max_effort,
        })
    }

    /// The subgoal sent for a plan's tool pose (the phase's offset applied): the target
    /// the phase is judged reached against.
    pub fn planned(&mut self, position: &Vector3<f64>, rotation: &Matrix3<f64>) -> Vector3<f64> {
        let p = self.task.subgoal(self.offset, position, rotation);
        self.last_subgoal = Some((p, *rotation));
        p
    }

    /// The subgoal sent for a recovery (`mode`) at `position`: relaxed, the phase's goal
    /// for the fabric alone (its offset too), reached as a plan's would be; a yield's
    /// back-off reaches no phase.
    pub fn recovered(
        &mut self,
        mode: &Behaviour,
        position: &Vector3<f64>,
        rotation: &Matrix3<f64>,
    ) -> Vector3<f64> {
        let p = match mode {
            Behaviour::Relaxed => self.task.subgoal(self.offset, position, rotation),
            _ => {
                self.task.forget_target();
                *position
            }
        };
        self.last_subgoal = Some((p, *rotation));
        p
    }

    /// `rgf_msgs/TaskState` now.
    pub fn state_msg(&self, stamp: builtin::Time) -> TaskStateMsg {
        let s = &self.task.stats;
        let current = self.task.current();
        let job = current.map_or(self.names.len(), |c| c.0);
        TaskStateMsg {
            header: Header::new(stamp, "world"),
            task_seq: self.task_seq,
            phase: current.map_or("", |c| phase_name(c.1)).into(),
            job: job as u32,
            object: self.names.get(job).cloned().unwrap_or_default(),
            held: self.held,
            jobs: self.names.len() as u32,
            placed: s.placed,
            timeouts: s.timeouts,
            grasp_failures: s.grasp_failures,
            drops: s.drops,
            retries: s.retries,
            stopped_holding: s.stopped_holding,
            stopped_dropped: s.stopped_dropped,
            home_reached: s.home_reached,
        }
    }
}

#[cfg(test)]
mod tests;
