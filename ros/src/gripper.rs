//! The ROS 2 half of the Gen3 Lite gripper ([`rgf_hal::gripper`]): a
//! `control_msgs/action/GripperCommand` client for ros2_kortex's
//! `gen3_lite_2f_gripper_controller` (hal.toml `gripper.action`), and the finger joint
//! (`gripper.joint`) read from `kinova.joint_state_topic`.
//!
//! It runs on the ROS 2 thread, never on the RT thread: each [`GripperBridge::spin`] pass
//! hands the newest finger position to the driver (stamped with the loop clock), sends the
//! driver's newest goal once the action server is discovered (a goal waiting for a server
//! that never appears becomes the driver's accept timeout), polls the goal and result
//! responses and the feedback without blocking, and forwards cancels. Everything the driver
//! decides (held, timeouts, faults) is in [`rgf_hal::gripper::KortexGripper`]; this side
//! only translates. The controller's bridge thread serves it through [`crate::hw`]
//! (`Hardware::gripper`) when `gripper.driver = "kortex"`.

use super::msgs::sensor_msgs::JointState;
use super::node::{qos, RosNode, Subscription};
use futures::FutureExt;
use rgf_hal::config::HalConfig;
use rgf_hal::gripper::{GoalOutcome, GripperEvent, GripperLink, GripperRequest};
use rgf_hal::Time;
use ros2_client::action::{ActionClient, ActionClientQosPolicies, GoalId, GoalStatusEnum};
use ros2_client::{ActionTypeName, RmwRequestId, ServiceMapping};
use serde::Serialize;

/// ros2-client's action API, for peers that serve the action (the system tests' fake
/// ros2_kortex gripper controller).
pub mod action_api {
    pub use ros2_client::action::*;
    pub use ros2_client::{
        action_msgs, builtin_interfaces, ActionTypeName, RmwRequestId, ServiceMapping,
    };
}

use crate::msgs::control_msgs::{
    self, GripperCommandFeedback, GripperCommandGoal, GripperCommandResult,
};

/// The action client of `GripperCommand`.
pub type GripperActionClient =
    ActionClient<GripperCommandGoal, GripperCommandResult, GripperCommandFeedback>;

/// The action's QoS (ROS 2's action defaults: reliable services and feedback, status
/// transient-local).
pub fn action_qos() -> ActionClientQosPolicies {
    ActionClientQosPolicies {
        goal_service: qos::reliable(10),
        result_service: qos::reliable(10),
        cancel_service: qos::reliable(10),
        feedback_subscription: qos::reliable(10),
        status_subscription: qos::latched(1),
    }
}

/// The gripper driver's non-RT end and its names.
#[derive(Debug)]
pub struct GripperSide {
    /// The driver's queues.
    pub link: GripperLink,
    /// `GripperCommand` action name.
    pub action: String,
    /// The finger joint's name in `/joint_states` (with `kinova.joint_prefix`).
    pub joint: String,
    /// `sensor_msgs/JointState` in.
    pub joint_state_topic: String,
}

impl GripperSide {
    /// From hal.toml `[gripper]` (and `[kinova]`'s prefix and joint-state topic).
    pub fn from_config(link: GripperLink, hal: &HalConfig) -> Self {
        Self {
            link,
            action: hal.gripper.action.clone(),
            joint: format!("{}{}", hal.kinova.joint_prefix, hal.gripper.joint),
            joint_state_topic: hal.kinova.joint_state_topic.clone(),
        }
    }
}

/// What the gripper's ROS 2 side received, sent and refused.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct GripperCounters {
    /// Joint-state messages received.
    pub joint_states_received: u64,
    /// Finger positions handed to the driver.
    pub positions_accepted: u64,
    /// Joint states without the finger joint, or with it non-finite or malformed.
    pub positions_rejected: u64,
    /// Goals sent to the action server.
    pub goals_sent: u64,
    /// Goals superseded by a newer one before they could be sent.
    pub goals_superseded: u64,
    /// Goals accepted.
    pub goals_accepted: u64,
    /// Goals rejected.
    pub goals_rejected: u64,
    /// Feedback messages on the current goal.
    pub feedback: u64,
    /// Results of the current goal.
    pub results: u64,
    /// Cancel requests sent.
    pub cancels_sent: u64,
    /// Goal, result or cancel requests that could not be written.
    pub send_errors: u64,
    /// Errors reading responses or feedback.
    pub read_errors: u64,
    /// Events the driver's queue had no room for.
    pub events_dropped: u64,
}

/// The finger joint's position in a `JointState`: `None` when missing, named twice,
/// non-finite or the arrays are malformed.
pub fn finger_position(m: &JointState, joint: &str) -> Option<f64> {
    if m.position.len() != m.name.len() {
        return None;
    }
    let mut it = m.name.iter().enumerate().filter(|(_, n)| *n == joint);
    let (k, _) = it.next()?;
    if it.next().is_some() {
        return None;
    }
    Some(m.position[k]).filter(|p| p.is_finite())
}

/// The terminal status as the driver's outcome (anything not succeeded or canceled is an
/// abort).
pub fn outcome(s: GoalStatusEnum) -> GoalOutcome {
    match s {
        GoalStatusEnum::Succeeded => GoalOutcome::Succeeded,
        GoalStatusEnum::Canceled => GoalOutcome::Canceled,
        _ => GoalOutcome::Aborted,
    }
}

#[derive(Debug)]
struct InFlight {
    id: u32,
    goal_id: GoalId,
    /// The goal response not yet received.
    goal_req: Option<RmwRequestId>,
    result_req: Option<RmwRequestId>,
    cancel: bool,
}

/// The gripper's action client and finger-joint subscription.
pub struct GripperBridge {
    side: GripperSide,
    client: GripperActionClient,
    states: Subscription<JointState>,
    /// The newest goal not yet sent (id, goal).
    pending: Option<(u32, GripperCommandGoal)>,
    inflight: Option<InFlight>,
    counters: GripperCounters,
}

impl std::fmt::Debug for GripperBridge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GripperBridge")
            .field("action", &self.side.action)
            .field("joint", &self.side.joint)
            .field("counters", &self.counters)
            .finish()
    }
}

impl GripperBridge {
    /// The action client and subscription on `node`.
    pub fn new(node: &mut RosNode, side: GripperSide) -> Result<Self, String> {
        let name = node.name(&side.action)?;
        let (pkg, ty) = control_msgs::ACTION;
        let client = node
            .node
            .create_action_client(
                ServiceMapping::Enhanced,
                &name,
                &ActionTypeName::new(pkg, ty),
                action_qos(),
            )
            .map_err(|e| format!("action client {}: {e:?}", side.action))?;
        let states = node.subscription(&side.joint_state_topic, qos::sensor(10))?;
        Ok(Self {
            side,
            client,
            states,
            pending: None,
            inflight: None,
            counters: GripperCounters::default(),
        })
    }

    /// The counters.
    pub fn counters(&self) -> GripperCounters {
        let mut c = self.counters.clone();
        c.events_dropped = self.side.link.events_dropped;
        c
    }

    fn push(&mut self, e: GripperEvent) {
        self.side.link.push_event(e);
    }

    fn positions(&mut self, loop_now: &dyn Fn() -> Time) {
        let mut newest = None;
        loop {
            match self.states.take() {
                Ok(Some((m, _))) => {
                    self.counters.joint_states_received += 1;
                    match finger_position(&m, &self.side.joint) {
                        Some(p) => newest = Some(p),
                        None => self.counters.positions_rejected += 1,
                    }
                }
                Ok(None) => break,
                Err(_) => {
                    self.counters.read_errors += 1;
                    break;
                }
            }
        }
        if let Some(position_rad) = newest {
            self.counters.positions_accepted += 1;
            self.push(GripperEvent::Position {
                stamp: loop_now(),
                position_rad,
            });
        }
    }

    fn requests(&mut self) {
        while let Some(r) = self.side.link.pop_request() {
            match r {
                GripperRequest::Goal {
                    id,
                    position_rad,
                    max_effort,
                } => {
                    if self.pending.is_some() {
                        self.counters.goals_superseded += 1;
                    }
                    let command = control_msgs::GripperCommand {
                        position: position_rad,
                        max_effort,
                    };
                    self.pending = Some((id, GripperCommandGoal { command }));
                }
                GripperRequest::Cancel { id } => {
                    if self.pending.is_some_and(|(p, _)| p == id) {
                        self.pending = None;
                    }
                    if let Some(f) = self.inflight.as_mut().filter(|f| f.id == id) {
                        f.cancel = true;
                    }
                }
            }
        }
    }

    fn send_pending(&mut self, node: &RosNode) {
        let Some((id, goal)) = self.pending else {
            return;
        };
        // Discovered (goal request reader and response writer matched): never blocks.
        let ready = self
            .client
            .goal_client()
            .wait_for_service(&node.node)
            .now_or_never()
            .is_some();
        if !ready {
            return;
        }
        self.pending = None;
        match self.client.send_goal(goal) {
            Ok((req, goal_id)) => {
                self.counters.goals_sent += 1;
                self.inflight = Some(InFlight {
                    id,
                    goal_id,
                    goal_req: Some(req),
                    result_req: None,
                    cancel: false,
                });
            }
            Err(_) => {
                self.counters.send_errors += 1;
                self.push(GripperEvent::SendFailed { id });
            }
        }
    }

    fn poll_goal(&mut self) {
        let Some(f) = self.inflight.as_mut() else {
            return;
        };
        let (id, goal_id) = (f.id, f.goal_id);
        if let Some(req) = f.goal_req {
            match self.client.receive_goal_response(req) {
                Ok(None) => return,
                Err(_) => {
                    self.counters.read_errors += 1;
                    return;
                }
                Ok(Some(resp)) if !resp.accepted => {
                    self.counters.goals_rejected += 1;
                    self.inflight = None;
                    self.push(GripperEvent::Rejected { id });
                    return;
                }
                Ok(Some(_)) => {
                    self.counters.goals_accepted += 1;
                    f.goal_req = None;
                    match self.client.request_result(goal_id) {
                        Ok(r) => f.result_req = Some(r),
                        Err(_) => {
                            self.counters.send_errors += 1;
                            self.inflight = None;
                            self.push(GripperEvent::Accepted { id });
                            self.push(GripperEvent::SendFailed { id });
                            return;
                        }
                    }
                    self.push(GripperEvent::Accepted { id });
                }
            }
        }
        let Some(f) = self.inflight.as_mut() else {
            return;
        };
        if f.cancel {
            f.cancel = false;
            match self.client.cancel_goal(goal_id) {
                Ok(_) => self.counters.cancels_sent += 1,
                Err(_) => self.counters.send_errors += 1,
            }
        }
        loop {
            match self.client.receive_feedback(goal_id) {
                Ok(Some(fb)) => {
                    self.counters.feedback += 1;
                    self.push(GripperEvent::Feedback {
                        id,
                        position_rad: fb.position,
                        stalled: fb.stalled,
                        reached_goal: fb.reached_goal,
                    });
                }
                Ok(None) => break,
                Err(_) => {
                    self.counters.read_errors += 1;
                    break;
                }
            }
        }
        let Some(req) = self.inflight.as_ref().and_then(|f| f.result_req) else {
            return;
        };
        match self.client.receive_result(req) {
            Ok(Some((status, r))) => {
                self.counters.results += 1;
                self.inflight = None;
                self.push(GripperEvent::Result {
                    id,
                    outcome: outcome(status),
                    position_rad: r.position,
                    stalled: r.stalled,
                    reached_goal: r.reached_goal,
                });
            }
            Ok(None) => {}
            Err(_) => self.counters.read_errors += 1,
        }
    }

    /// One pass: finger position in, requests out, responses in. Never blocks.
    pub fn spin(&mut self, node: &RosNode, loop_now: &dyn Fn() -> Time) {
        self.positions(loop_now);
        self.requests();
        self.send_pending(node);
        self.poll_goal();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn js(name: &[&str], position: &[f64]) -> JointState {
        JointState {
            name: name.iter().map(|s| s.to_string()).collect(),
            position: position.to_vec(),
            ..Default::default()
        }
    }

    #[test]
    fn finger_position_by_name_and_refusals() {
        let j = "right_finger_bottom_joint";
        assert_eq!(
            finger_position(&js(&["joint_1", j, "joint_2"], &[1.0, 0.4, 2.0]), j),
            Some(0.4)
        );
        assert_eq!(finger_position(&js(&["joint_1"], &[1.0]), j), None);
        assert_eq!(finger_position(&js(&[j], &[f64::NAN]), j), None);
        assert_eq!(finger_position(&js(&[j, j], &[0.1, 0.2]), j), None);
        assert_eq!(finger_position(&js(&[j, "joint_1"], &[0.1]), j), None);
        // A prefix must match exactly.
        assert_eq!(
            finger_position(&js(&[j], &[0.1]), "left_right_finger_bottom_joint"),
            None
        );
    }

    #[test]
    fn statuses_map_to_outcomes() {
        assert_eq!(outcome(GoalStatusEnum::Succeeded), GoalOutcome::Succeeded);
        assert_eq!(outcome(GoalStatusEnum::Canceled), GoalOutcome::Canceled);
        for s in [
            GoalStatusEnum::Aborted,
            GoalStatusEnum::Unknown,
            GoalStatusEnum::Executing,
        ] {
            assert_eq!(outcome(s), GoalOutcome::Aborted);
        }
    }
}
