//! The node's pick-and-place link: `task` (`rgf_msgs/PickPlaceTask`) and `gripper_state`
//! (`rgf_msgs/GripperState`, from the controller) in; `gripper_command`
//! (`rgf_msgs/GripperCommand`, to the controller) and `task_state` (`rgf_msgs/TaskState`)
//! out. The task itself is [`TaskDriver`], which `rgf-sim` runs too; this file only moves
//! messages and decides which task runs:
//!
//! - a task is taken while none runs (none yet, or the last one ended); one arriving while
//!   another moves an object is refused (`Busy`), as is a bad one (the planner's candidate
//!   checks on every grasp and place) or one whose seq is not above the last taken; the
//!   same seq again is a resend, ignored;
//! - the hand is heard through `gripper_state` no older than `cycle.state_timeout_s`
//!   (older, or faulted: not heard — the task holds, and its phase times out);
//! - gripper commands are numbered from the node's start time in µs, so they keep
//!   increasing across restarts (the controller's bridge refuses a seq not above its last).

use rgf_planner::config::Topics;
use rgf_planner::task::drive::{gripper_observed, take_task, Step, TaskDriver};
use rgf_planner::task::{Observation, TaskConfig};
use rgf_ros::mio::{Interest, Registry, Token};
use rgf_ros::msgs::builtin;
use rgf_ros::msgs::rgf::{
    GripperCommand as GripperCommandMsg, GripperState as GripperStateMsg, PickPlaceTask,
    TaskState as TaskStateMsg,
};
use rgf_ros::node::{qos, Publisher, RosNode, Subscription};
use std::time::Instant;

/// What the link did, in the node's `--json` report.
#[derive(Debug, Default, serde::Serialize)]
pub struct TaskReport {
    /// Tasks taken.
    pub tasks_taken: u64,
    /// Tasks refused (bad, out of order, busy, no `[task]`).
    pub tasks_refused: u64,
    /// The last refusal.
    pub last_refusal: Option<String>,
    /// `gripper_state` messages heard.
    pub gripper_states: u64,
    /// Gripper commands published.
    pub gripper_commands: u64,
    /// Publications DDS refused (gripper_command, task_state).
    pub publish_errors: u64,
    /// The last task state published.
    pub state: Option<TaskStateMsg>,
}

/// The link's topics and its task.
pub struct TaskLink {
    cfg: Option<TaskConfig>,
    tasks: Subscription<PickPlaceTask>,
    gripper_states: Subscription<GripperStateMsg>,
    commands: Publisher<GripperCommandMsg>,
    states: Publisher<TaskStateMsg>,
    driver: Option<TaskDriver>,
    gripper: Option<(GripperStateMsg, Instant)>,
    /// The first gripper command's seq, less one.
    gripper_seq0: u64,
    /// `cycle.state_timeout_s`.
    state_timeout_s: f64,
    /// Counters.
    pub report: TaskReport,
}

impl TaskLink {
    /// The topics on `node`; tasks are refused without `cfg` (`[task]`); the hand is heard
    /// through a `gripper_state` no older than `state_timeout_s`.
    pub fn new(
        node: &mut RosNode,
        t: &Topics,
        cfg: Option<TaskConfig>,
        gripper_seq0: u64,
        state_timeout_s: f64,
    ) -> Result<Self, String> {
        Ok(Self {
            cfg,
            state_timeout_s,
            tasks: node.subscription(&t.task, qos::reliable(4))?,
            gripper_states: node.subscription(&t.gripper_state, qos::sensor(1))?,
            commands: node.publisher(&t.gripper_command, qos::reliable(10))?,
            states: node.publisher(&t.task_state, qos::latched(1))?,
            driver: None,
            gripper: None,
            gripper_seq0,
            report: TaskReport::default(),
        })
    }

    /// Registers the two subscriptions with `tokens` (for the node's poll to wake on).
    pub fn register(&mut self, r: &Registry, tokens: (usize, usize)) -> Result<(), String> {
        r.register(&mut self.tasks, Token(tokens.0), Interest::READABLE)
            .and_then(|()| {
                r.register(
                    &mut self.gripper_states,
                    Token(tokens.1),
                    Interest::READABLE,
                )
            })
            .map_err(|e| e.to_string())
    }

    /// The last `gripper_state`, if no older than `cycle.state_timeout_s`.
    fn fresh_gripper(&self) -> Option<&GripperStateMsg> {
        self.gripper
            .as_ref()
            .filter(|(_, at)| at.elapsed().as_secs_f64() <= self.state_timeout_s)
            .map(|(m, _)| m)
    }

    /// Whether a task is under way (it owns the subgoal).
    pub fn running(&self) -> bool {
        self.driver.as_ref().is_some_and(|d| d.running())
    }

    /// Every message since the last call: tasks taken or refused (logged), the hand's state
    /// kept. `now_s`: the node's clock.
    pub fn take(&mut self, now_s: f64, ns: &str) {
        while let Ok(Some((m, _))) = self.gripper_states.take() {
            self.report.gripper_states += 1;
            self.gripper = Some((m, Instant::now()));
        }
        while let Ok(Some((m, _))) = self.tasks.take() {
            let held = self
                .fresh_gripper()
                .and_then(gripper_observed)
                .map(|g| g.held);
            match take_task(
                &mut self.driver,
                self.cfg,
                &m,
                now_s,
                self.gripper_seq0,
                held,
            ) {
                Ok(true) => {
                    self.report.tasks_taken += 1;
                    tracing::info!("{ns}: task {} taken: {} jobs", m.seq, m.jobs.len());
                }
                Ok(false) => {}
                Err(e) => {
                    self.report.tasks_refused += 1;
                    tracing::warn!("{ns}: {e}");
                    self.report.last_refusal = Some(e.to_string());
                }
            }
        }
    }

    /// The task's step this cycle (`None`: no task runs, the candidate topics lead), from
    /// the tool pose at the fresh joint state; publishes its gripper command, if any.
    pub fn begin(
        &mut self,
        now_s: f64,
        tool: (nalgebra::Vector3<f64>, nalgebra::Matrix3<f64>),
        waiting: bool,
    ) -> Option<Step> {
        if !self.running() {
            return None;
        }
        let heard = self.fresh_gripper();
        let (gripper, heard_seq) = (heard.and_then(gripper_observed), heard.map(|m| m.last_seq));
        let d = self.driver.as_mut()?;
        let obs = Observation {
            tool_position: tool.0,
            tool_rotation: tool.1,
            gripper,
            waiting,
        };
        let step = d.begin(now_s, &obs);
        if let Some(c) = d.gripper_command(builtin::Time::now(), now_s, heard_seq) {
            match self.commands.publish(c) {
                Ok(()) => self.report.gripper_commands += 1,
                Err(_) => self.report.publish_errors += 1,
            }
        }
        Some(step)
    }

    /// A cycle without a fresh joint state: the task's phase clock stops (the controller
    /// holds), and its state goes out as it is.
    pub fn blind(&mut self, now_s: f64) {
        if let Some(d) = self.driver.as_mut().filter(|d| d.running()) {
            d.task.blind(now_s);
            self.publish_state();
        }
    }

    /// The task that ran last, if it has ended: (seq, placed, jobs).
    pub fn ended(&self) -> Option<(u64, u32, usize)> {
        let d = self.driver.as_ref().filter(|d| !d.running())?;
        Some((d.task_seq(), d.task.stats.placed, d.task.jobs_len()))
    }

    /// The task's driver (once a task was taken): the subgoal a plan or a recovery sends.
    pub fn driver(&mut self) -> Option<&mut TaskDriver> {
        self.driver.as_mut()
    }

    /// Publishes the task's state (once a task was taken).
    pub fn publish_state(&mut self) {
        let Some(d) = &self.driver else {
            return;
        };
        let m = d.state_msg(builtin::Time::now());
        if self.states.publish(m.clone()).is_err() {
            self.report.publish_errors += 1;
        }
        self.report.state = Some(m);
    }
}
