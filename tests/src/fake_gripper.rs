//! A fake ros2_kortex `gen3_lite_2f_gripper_controller`: a `control_msgs/action/GripperCommand`
//! server written with ros2-client's action server, for the HAL's `KortexGripper` and the
//! controller's ROS 2 half (`rgf_ros::gripper`) over real DDS.
//!
//! [`FakeGripperController`] behaves as `position_controllers/GripperActionController` does
//! with ros2_kortex's `allow_stalling: true`: it accepts every goal (preempting, i.e.
//! canceling, the running one), moves the finger joint at a finite speed
//! ([`SPEED_RAD_S`], the URDF's limit) within the joint's travel `[0, `[`TRAVEL_RAD`]`]`,
//! and ends the goal succeeded, either `reached_goal` within [`GOAL_TOLERANCE_RAD`] of the
//! goal, or `stalled` once the fingers have not moved for [`STALL_TIMEOUT_S`] short of it (an
//! object between them, [`Ctl::contact_rad`]). It publishes goal statuses and, unless made
//! without, the finger joint in `/joint_states` beside the arm's six (at 0); it also publishes
//! position feedback, which the Jazzy controller does not (the driver does not need it; it
//! is counted). It can abort a goal on request ([`Ctl::abort_next`]). A cancel request
//! cancels the running goal (ros2-client keeps the request's goal id private; the driver
//! only ever cancels its current one). Names (action, joint, topic) come from hal.toml.
//!
//! It runs on whatever thread calls [`FakeGripperController::step`] (every few ms; the node's
//! own ros2-client spinner thread aside). What the test sets and what the fake saw are in a
//! shared [`Ctl`], so a test may step the fake on a thread of its own and still steer it
//! through [`FakeGripperController::ctl`].

use rgf_hal::config::HalConfig;
use rgf_ros::gripper::action_api::{
    self as act, action_msgs, builtin_interfaces, ActionTypeName, GoalId, GoalStatusEnum,
    ServiceMapping,
};
use rgf_ros::msgs::builtin;
use rgf_ros::msgs::control_msgs::{
    GripperCommandFeedback, GripperCommandGoal, GripperCommandResult, ACTION,
};
use rgf_ros::msgs::sensor_msgs::JointState;
use rgf_ros::msgs::std_msgs::Header;
use rgf_ros::node::{qos, Publisher, RosNode};
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Finger speed, rad/s (the URDF's velocity limit of `right_finger_bottom_joint`).
pub const SPEED_RAD_S: f64 = 0.6;
/// The finger joint's travel, rad (URDF: revolute [0, 0.85]); goals are clamped to it.
pub const TRAVEL_RAD: f64 = 0.85;
/// GripperActionController's default goal tolerance, rad.
pub const GOAL_TOLERANCE_RAD: f64 = 0.01;
/// GripperActionController's default stall timeout, s.
pub const STALL_TIMEOUT_S: f64 = 1.0;
/// GripperActionController's default stall velocity threshold, rad/s.
pub const STALL_VELOCITY: f64 = 0.001;
/// How long after acceptance a goal marked by [`Ctl::abort_next`] is aborted.
pub const ABORT_AFTER: Duration = Duration::from_millis(300);
/// The longest step integrated at once, s.
const MAX_DT_S: f64 = 0.05;

type Server = act::ActionServer<GripperCommandGoal, GripperCommandResult, GripperCommandFeedback>;

/// What the test tells the fake, and what the fake saw (shared with the fake, see
/// [`FakeGripperController::ctl`]). Counters count since the fake was made.
#[derive(Debug, Default, Clone)]
pub struct Ctl {
    /// An object between the fingers: closing fingers stop at this finger angle, rad, and a
    /// closing goal past it ends `stalled` after the stall timeout. `None`: nothing between
    /// them (closing goes to the goal, `reached_goal`). It stops fingers closing through
    /// it only: set while they are closed past it, it acts once they have opened below it.
    pub contact_rad: Option<f64>,
    /// Abort the next goal received, [`ABORT_AFTER`] after accepting it (reset on use).
    pub abort_next: bool,
    /// (position rad, max_effort) of every goal received, in order.
    pub goals: Vec<(f64, f64)>,
    /// Goals canceled because a new goal came while they ran.
    pub preempted: u64,
    /// Cancel requests received (with or without a goal running).
    pub cancel_requests: u64,
    /// Running goals canceled by a cancel request.
    pub canceled: u64,
    /// Goals succeeded `reached_goal`.
    pub reached: u64,
    /// Goals succeeded `stalled` (closed on an object).
    pub stalled: u64,
    /// Goals aborted.
    pub aborted: u64,
    /// Feedback messages sent.
    pub feedback_sent: u64,
    /// Result responses sent.
    pub results_sent: u64,
    /// The result of the goal that ended last (preempted and canceled ones included).
    pub last_result: Option<GripperCommandResult>,
}

/// How a goal ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum End {
    Preempted,
    Canceled,
    Aborted,
    Reached,
    Stalled,
}

impl End {
    fn status(self) -> GoalStatusEnum {
        match self {
            Self::Preempted | Self::Canceled => GoalStatusEnum::Canceled,
            Self::Aborted => GoalStatusEnum::Aborted,
            Self::Reached | Self::Stalled => GoalStatusEnum::Succeeded,
        }
    }

    fn count(self, c: &mut Ctl) {
        *match self {
            Self::Preempted => &mut c.preempted,
            Self::Canceled => &mut c.canceled,
            Self::Aborted => &mut c.aborted,
            Self::Reached => &mut c.reached,
            Self::Stalled => &mut c.stalled,
        } += 1;
    }
}

/// The goal the fingers are moving for.
#[derive(Debug)]
struct ActiveGoal {
    id: GoalId,
    target: f64,
    max_effort: f64,
    last_move: Instant,
    abort_at: Option<Instant>,
}

/// The fake gripper controller, node `/robot1/fake_gripper_controller`. See the module docs.
pub struct FakeGripperController {
    _node: RosNode,
    server: Server,
    /// `/joint_states` (six arm joints at 0 and the finger), when publishing them.
    js_pub: Option<Publisher<JointState>>,
    names: Vec<String>,
    q: f64,
    last: Instant,
    active: Option<ActiveGoal>,
    results: BTreeMap<GoalId, (GoalStatusEnum, GripperCommandResult)>,
    statuses: BTreeMap<GoalId, GoalStatusEnum>,
    waiting: Vec<(act::RmwRequestId, GoalId)>,
    ctl: Arc<Mutex<Ctl>>,
}

impl std::fmt::Debug for FakeGripperController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FakeGripperController")
            .field("finger_rad", &self.q)
            .field("active", &self.active)
            .field("publishes_joint_states", &self.js_pub.is_some())
            .finish_non_exhaustive()
    }
}

impl FakeGripperController {
    /// The fake on DDS `domain` (loopback only: sets `RGF_DDS_NETWORKS=127.0.0.1`), serving
    /// `hal.gripper.action`, fingers open. With `publish_joint_states` it publishes the
    /// finger (`hal.gripper.joint`, with `kinova.joint_prefix`) and the arm's six joints at
    /// 0 on `kinova.joint_state_topic` each step; without, something else must (e.g.
    /// [`crate::fake_kortex::FakeKortex`] with its `finger_rad` set from
    /// [`Self::finger_rad`]). Panics when the node or an endpoint cannot be made.
    pub fn new(domain: u16, hal: &HalConfig, publish_joint_states: bool) -> Self {
        std::env::set_var("RGF_DDS_NETWORKS", "127.0.0.1");
        let mut node = RosNode::new("robot1", "fake_gripper_controller", domain).expect("node");
        let server = action_server(&mut node, &hal.gripper.action);
        let prefix = &hal.kinova.joint_prefix;
        let mut names: Vec<String> = (1..=6).map(|i| format!("{prefix}joint_{i}")).collect();
        names.push(format!("{prefix}{}", hal.gripper.joint));
        let js_pub = publish_joint_states.then(|| {
            node.publisher(&hal.kinova.joint_state_topic, qos::reliable(10))
                .expect("joint state publisher")
        });
        Self {
            _node: node,
            server,
            js_pub,
            names,
            q: 0.0,
            last: Instant::now(),
            active: None,
            results: BTreeMap::new(),
            statuses: BTreeMap::new(),
            waiting: Vec::new(),
            ctl: Arc::new(Mutex::new(Ctl::default())),
        }
    }

    /// The shared [`Ctl`]: a handle to steer and watch the fake from another thread.
    pub fn ctl(&self) -> Arc<Mutex<Ctl>> {
        self.ctl.clone()
    }

    /// A copy of the [`Ctl`] now (settings and counters).
    pub fn counters(&self) -> Ctl {
        self.lock().clone()
    }

    /// Puts an object between the fingers at finger angle `rad`, or takes it away (`None`):
    /// [`Ctl::contact_rad`].
    pub fn set_object(&self, rad: Option<f64>) {
        self.lock().contact_rad = rad;
    }

    /// Aborts the next goal received: [`Ctl::abort_next`].
    pub fn abort_next(&self) {
        self.lock().abort_next = true;
    }

    /// The finger joint's position, rad (0 = open).
    pub fn finger_rad(&self) -> f64 {
        self.q
    }

    /// Whether a goal is running (the fingers moving or about to stall).
    pub fn busy(&self) -> bool {
        self.active.is_some()
    }

    /// Takes goals, cancel and result requests, moves the fingers by the time since the last
    /// step (at most 50 ms), ends the goal when it is reached, stalled or to be aborted (else
    /// sends feedback), answers the result requests of ended goals and, if it does, publishes
    /// the joint state. Panics on a DDS error.
    pub fn step(&mut self) {
        let now = Instant::now();
        let dt = now.duration_since(self.last).as_secs_f64().min(MAX_DT_S);
        self.last = now;
        self.take_goals(now);
        self.take_cancels();
        while let Some((req, r)) = self.server.receive_result_request().expect("result read") {
            self.waiting.push((req, r.goal_id));
        }
        self.move_fingers(now, dt);
        self.answer_results();
        self.publish_joint_state();
    }

    fn lock(&self) -> MutexGuard<'_, Ctl> {
        self.ctl.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Accepts every new goal, preempting the running one.
    fn take_goals(&mut self, now: Instant) {
        while let Some((req, g)) = self.server.receive_goal().expect("goal read") {
            let (position, max_effort) = (g.goal.command.position, g.goal.command.max_effort);
            let abort = {
                let mut c = self.lock();
                c.goals.push((position, max_effort));
                std::mem::take(&mut c.abort_next)
            };
            self.finish(End::Preempted);
            self.server
                .send_goal_response(
                    req,
                    act::SendGoalResponse {
                        accepted: true,
                        stamp: builtin_interfaces::Time::now(),
                    },
                )
                .expect("goal response");
            self.active = Some(ActiveGoal {
                id: g.goal_id,
                target: position.clamp(0.0, TRAVEL_RAD),
                max_effort,
                last_move: now,
                abort_at: abort.then(|| now + ABORT_AFTER),
            });
            self.statuses.insert(g.goal_id, GoalStatusEnum::Executing);
            self.publish_statuses();
        }
    }

    /// Cancels the running goal for every cancel request (see the module docs).
    fn take_cancels(&mut self) {
        while let Some((req, _)) = self.server.receive_cancel_request().expect("cancel read") {
            self.lock().cancel_requests += 1;
            let running = self.active.as_ref().map(|g| g.id);
            self.finish(End::Canceled);
            let goals_canceling = running
                .map(|goal_id| action_msgs::GoalInfo {
                    goal_id,
                    stamp: builtin_interfaces::Time::now(),
                })
                .into_iter()
                .collect();
            let return_code = if running.is_some() {
                action_msgs::CancelGoalResponseEnum::None
            } else {
                action_msgs::CancelGoalResponseEnum::UnknownGoal
            };
            self.server
                .send_cancel_response(
                    req,
                    action_msgs::CancelGoalResponse {
                        return_code,
                        goals_canceling,
                    },
                )
                .expect("cancel response");
        }
    }

    /// Moves the fingers `dt` towards the running goal (stopping at an object while
    /// closing), then ends the goal or sends feedback.
    fn move_fingers(&mut self, now: Instant, dt: f64) {
        let contact = self.lock().contact_rad;
        let Some(g) = &mut self.active else { return };
        let old = self.q;
        let step = SPEED_RAD_S * dt;
        let mut q = old + (g.target - old).clamp(-step, step);
        if let Some(c) = contact.filter(|c| old <= *c && q > *c) {
            q = c;
        }
        self.q = q;
        let v = if dt > 0.0 { (q - old) / dt } else { 0.0 };
        if v.abs() > STALL_VELOCITY {
            g.last_move = now;
        }
        let stalled = now.duration_since(g.last_move).as_secs_f64() > STALL_TIMEOUT_S;
        let (id, target, max_effort) = (g.id, g.target, g.max_effort);
        if g.abort_at.is_some_and(|t| now >= t) {
            self.finish(End::Aborted);
        } else if (target - q).abs() < GOAL_TOLERANCE_RAD {
            self.finish(End::Reached);
        } else if stalled {
            // allow_stalling: true — a stall is a success.
            self.finish(End::Stalled);
        } else {
            self.send_feedback(id, q, max_effort);
        }
    }

    fn send_feedback(&mut self, id: GoalId, position: f64, effort: f64) {
        let fb = GripperCommandFeedback {
            position,
            effort,
            stalled: false,
            reached_goal: false,
        };
        self.server.send_feedback(id, fb).expect("feedback");
        self.lock().feedback_sent += 1;
    }

    /// Ends the running goal, if any, as `end`: its result kept for result requests, its
    /// status published.
    fn finish(&mut self, end: End) {
        let Some(g) = self.active.take() else { return };
        let r = GripperCommandResult {
            position: self.q,
            effort: g.max_effort,
            stalled: end == End::Stalled,
            reached_goal: end == End::Reached,
        };
        {
            let mut c = self.lock();
            end.count(&mut c);
            c.last_result = Some(r);
        }
        self.results.insert(g.id, (end.status(), r));
        self.statuses.insert(g.id, end.status());
        self.publish_statuses();
    }

    fn publish_statuses(&self) {
        let status_list = self
            .statuses
            .iter()
            .map(|(id, s)| action_msgs::GoalStatus {
                goal_info: action_msgs::GoalInfo {
                    goal_id: *id,
                    stamp: builtin_interfaces::Time::now(),
                },
                status: *s,
            })
            .collect();
        self.server
            .send_goal_statuses(action_msgs::GoalStatusArray { status_list })
            .expect("statuses");
    }

    /// Answers the result requests whose goal has ended.
    fn answer_results(&mut self) {
        let mut i = 0;
        while i < self.waiting.len() {
            let (req, id) = self.waiting[i];
            if let Some(&(status, result)) = self.results.get(&id) {
                self.server
                    .send_result(req, act::GetResultResponse { status, result })
                    .expect("result");
                self.lock().results_sent += 1;
                self.waiting.swap_remove(i);
            } else {
                i += 1;
            }
        }
    }

    fn publish_joint_state(&self) {
        let Some(js) = &self.js_pub else { return };
        let mut position = vec![0.0; 6];
        position.push(self.q);
        js.publish(JointState {
            header: Header::new(builtin::Time::now(), ""),
            name: self.names.clone(),
            velocity: vec![0.0; 7],
            effort: vec![0.0; 7],
            position,
        })
        .expect("joint state");
    }
}

/// The `GripperCommand` action server on `action` (ROS 2's action QoS: reliable services
/// and feedback, status transient-local).
fn action_server(node: &mut RosNode, action: &str) -> Server {
    let name = node.name(action).expect("action name");
    let q = || qos::reliable(10);
    node.node
        .create_action_server(
            ServiceMapping::Enhanced,
            &name,
            &ActionTypeName::new(ACTION.0, ACTION.1),
            act::ActionServerQosPolicies {
                goal_service: q(),
                result_service: q(),
                cancel_service: q(),
                feedback_publisher: q(),
                status_publisher: qos::latched(1),
            },
        )
        .expect("action server")
}
