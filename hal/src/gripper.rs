//! The Gen3 Lite's 2-finger gripper through ros2_kortex's `GripperCommand` action: the
//! transport-agnostic driver logic (goal → state, held detection, timeouts, faults).
//!
//! # What ros2_kortex ships (Jazzy)
//!
//! `gen3_lite_2f_gripper_controller`, a `position_controllers/GripperActionController` on
//! `right_finger_bottom_joint` with `allow_stalling: true`, serving the action
//! `/gen3_lite_2f_gripper_controller/gripper_cmd` (`control_msgs/action/GripperCommand`).
//! A goal's `command.position` is the finger joint's angle in rad (0 = open; the kortex
//! hardware interface maps 0.81 rad to 100 % closed), `command.max_effort` is only echoed
//! into the result by the position variant. The goal ends with `reached_goal` (within the
//! controller's `goal_tolerance`, 0.01 rad) or, when the fingers stop moving for
//! `stall_timeout` (1 s) short of it, `stalled` — which `allow_stalling` makes a *success*,
//! not an abort: that is what closing on an object looks like (with `allow_stalling: false`
//! a stall aborts, which this driver reports as a fault: keep ros2_kortex's setting). The
//! Jazzy controller publishes no feedback (ros2_controllers `jazzy`,
//! `gripper_action_controller_impl.hpp`); the finger position comes from `/joint_states`,
//! and feedback, where a server sends it, only updates the position.
//!
//! # Threads
//!
//! The ROS 2 thread of the controller owns the gripper's action client
//! (`rgf_controller::ros::gripper`): it sends goals, waits for the goal and result
//! responses and reads the finger joint from `/joint_states`, never on the RT thread. This
//! driver is the RT side: [`Gripper::command`] enqueues a [`GripperRequest`] and returns,
//! [`Gripper::read`] drains [`GripperEvent`]s; both through lock-free SPSC queues
//! ([`GripperLink`] is the non-RT end), so the RT side only ever sees a snapshot and never
//! waits for the action. Capacities are fixed; nothing allocates after [`KortexGripper::new`].
//!
//! # Faults and the stop
//!
//! A goal the server rejects, aborts or cancels (not on our request), a goal not accepted
//! within `accept_timeout_s` (no server) or not finished within `goal_timeout_s`, finger
//! positions older than `state_timeout_s`, or a goal the ROS 2 side could not send: the
//! driver latches the fault, cancels its goal (the controller then holds the fingers where
//! they are; they never open by themselves), reports `held = false` and returns the fault
//! from every [`Gripper::read`] and [`Gripper::command`] until deactivated. A caller on the
//! RT loop treats that `Err` as it treats the arm's: a HAL fault, whose [`ErrorKind`] ends
//! in the loop's controlled stop. (Not wired yet: the task layer owns the gripper's calls.)
//!
//! # Held
//!
//! Held when a closing goal succeeds `stalled`, not `reached_goal`, at least `held_margin`
//! short of its target; no longer held when the fingers then close `slip_tolerance` further
//! (the object slipped out), when a goal opens past the holding position, or on a fault.

use core::time::Duration;

use crate::config::GripperConfig;
use crate::error::{Error, ErrorKind};
use crate::spsc::{self, Rx, Tx};
use crate::time::{Clock, Time};
use crate::traits::{
    ErrorType, Gripper, GripperCommand, GripperState, Lifecycle, LifecycleState, StateError,
    Transition,
};

/// Capacity of the request queue (RT → non-RT).
pub const REQUEST_QUEUE: usize = 8;
/// Capacity of the event queue (non-RT → RT).
pub const EVENT_QUEUE: usize = 64;

/// What the RT side asks the ROS 2 thread to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GripperRequest {
    /// Send a `GripperCommand` goal (it preempts the previous one at the server).
    Goal {
        /// This driver's goal number.
        id: u32,
        /// `command.position`, rad of the finger joint.
        position_rad: f64,
        /// `command.max_effort`.
        max_effort: f64,
    },
    /// Cancel goal `id` (the controller then holds the fingers where they are).
    Cancel {
        /// goal number
        id: u32,
    },
}

/// How a goal ended (`action_msgs/GoalStatus`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalOutcome {
    /// SUCCEEDED (reached, or stalled with `allow_stalling`).
    Succeeded,
    /// ABORTED (or any status that is not a terminal success or cancel).
    Aborted,
    /// CANCELED (preempted by a newer goal, or on request).
    Canceled,
}

/// What the ROS 2 thread hands the RT side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GripperEvent {
    /// The finger joint's position from `/joint_states`, stamped on receipt (loop clock).
    Position {
        /// receipt time
        stamp: Time,
        /// rad
        position_rad: f64,
    },
    /// The server accepted goal `id`.
    Accepted {
        /// goal number
        id: u32,
    },
    /// The server rejected goal `id`.
    Rejected {
        /// goal number
        id: u32,
    },
    /// Goal `id` could not be sent (DDS write error).
    SendFailed {
        /// goal number
        id: u32,
    },
    /// Feedback on goal `id`.
    Feedback {
        /// goal number
        id: u32,
        /// rad
        position_rad: f64,
        /// stalled
        stalled: bool,
        /// reached_goal
        reached_goal: bool,
    },
    /// Goal `id` ended.
    Result {
        /// goal number
        id: u32,
        /// its terminal status
        outcome: GoalOutcome,
        /// rad
        position_rad: f64,
        /// stalled
        stalled: bool,
        /// reached_goal
        reached_goal: bool,
    },
}

/// The non-RT end of the gripper driver's queues.
#[derive(Debug)]
pub struct GripperLink {
    events: Tx<GripperEvent>,
    requests: Rx<GripperRequest>,
    /// Events the RT side had no room for.
    pub events_dropped: u64,
}

impl GripperLink {
    /// Hand an event to the RT side (dropped and counted if its queue is full).
    pub fn push_event(&mut self, e: GripperEvent) -> bool {
        let ok = self.events.enqueue(e).is_ok();
        if !ok {
            self.events_dropped += 1;
        }
        ok
    }
    /// The next request to carry out.
    pub fn pop_request(&mut self) -> Option<GripperRequest> {
        self.requests.dequeue()
    }
}

/// What timed out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GripperTimeout {
    /// No finger position at activation.
    NoState,
    /// Finger positions stopped arriving.
    State,
    /// A goal was neither accepted nor rejected (no action server).
    Accept,
    /// A goal did not finish.
    Goal,
}

/// Errors of the gripper driver.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum GripperError {
    /// Wrong lifecycle state.
    #[error(transparent)]
    State(#[from] StateError),
    /// A command field was non-finite or outside [0, 1].
    #[error("gripper command {field} = {value} outside [0, 1]")]
    OutOfRange {
        /// "position" or "max_effort"
        field: &'static str,
        /// the value
        value: f64,
    },
    /// Something did not answer in time.
    #[error("gripper: {what:?} timeout after {ms} ms")]
    Timeout {
        /// what
        what: GripperTimeout,
        /// how long it waited, ms
        ms: u64,
    },
    /// The server rejected a goal.
    #[error("gripper: goal {id} rejected by the action server")]
    Rejected {
        /// goal number
        id: u32,
    },
    /// The server aborted a goal.
    #[error("gripper: goal {id} aborted at {position_rad:.3} rad (stalled {stalled})")]
    Aborted {
        /// goal number
        id: u32,
        /// finger position, rad
        position_rad: f64,
        /// the result's `stalled`
        stalled: bool,
    },
    /// A goal was canceled that this driver did not cancel (another client preempted it).
    #[error("gripper: goal {id} canceled by someone else")]
    Preempted {
        /// goal number
        id: u32,
    },
    /// The ROS 2 side could not send a goal, or the request queue was full.
    #[error("gripper: goal {id} could not be sent")]
    SendFailed {
        /// goal number
        id: u32,
    },
}

impl Error for GripperError {
    fn kind(&self) -> ErrorKind {
        match self {
            GripperError::State(e) => e.kind(),
            GripperError::OutOfRange { .. } => ErrorKind::OutOfRange,
            GripperError::Timeout { .. } => ErrorKind::Timeout,
            GripperError::Rejected { .. }
            | GripperError::Aborted { .. }
            | GripperError::Preempted { .. } => ErrorKind::DeviceFault,
            GripperError::SendFailed { .. } => ErrorKind::Bus,
        }
    }
}

/// Driver parameters (from [`GripperConfig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperParams {
    /// Finger joint angle at command 1, rad.
    pub closed_position_rad: f64,
    /// `max_effort` for an effort of 1.
    pub max_effort_full: f64,
    /// Stall margin for "held", stroke fraction.
    pub held_margin: f64,
    /// Further closing that means "slipped out", stroke fraction.
    pub slip_tolerance: f64,
    /// Goal acceptance watchdog.
    pub accept_timeout: Duration,
    /// Goal completion watchdog.
    pub goal_timeout: Duration,
    /// Finger position watchdog.
    pub state_timeout: Duration,
    /// Wait for a first position at activation.
    pub activate_timeout: Duration,
}

impl GripperParams {
    /// From the validated configuration.
    pub fn from_config(c: &GripperConfig) -> Self {
        GripperParams {
            closed_position_rad: c.closed_position_rad,
            max_effort_full: c.max_effort_full,
            held_margin: c.held_margin,
            slip_tolerance: c.slip_tolerance,
            accept_timeout: Duration::from_secs_f64(c.accept_timeout_s),
            goal_timeout: Duration::from_secs_f64(c.goal_timeout_s),
            state_timeout: Duration::from_secs_f64(c.state_timeout_s),
            activate_timeout: Duration::from_secs_f64(c.activate_timeout_s),
        }
    }
}

/// Counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GripperStats {
    /// Goals sent.
    pub goals: u64,
    /// Results of goals that were no longer current (preempted by a newer one).
    pub stale_results: u64,
    /// Objects that slipped out of a holding grasp.
    pub slips: u64,
    /// Events received.
    pub events: u64,
    /// Cancel requests the full request queue had no room for (the ROS 2 side is behind;
    /// the server's own stall detection or the next goal then ends the goal).
    pub cancels_dropped: u64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Sent, not yet accepted.
    Sent,
    /// Accepted, executing.
    Active,
    /// Finished (succeeded).
    Done,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Goal {
    id: u32,
    cmd: GripperCommand,
    sent: Time,
    phase: Phase,
}

/// The gripper driver (RT side).
#[derive(Debug)]
pub struct KortexGripper {
    params: GripperParams,
    events: Rx<GripperEvent>,
    requests: Tx<GripperRequest>,
    state: LifecycleState,
    position: f64,
    stamp: Option<Time>,
    goal: Option<Goal>,
    next_id: u32,
    /// The position at which an object is held.
    held_at: Option<f64>,
    latched: Option<GripperError>,
    stats: GripperStats,
}

impl KortexGripper {
    /// The driver and the non-RT end of its queues (allocated here, once).
    pub fn new(params: GripperParams) -> (Self, GripperLink) {
        let (ep, ec) = spsc::channel::<GripperEvent, EVENT_QUEUE>();
        let (rp, rc) = spsc::channel::<GripperRequest, REQUEST_QUEUE>();
        (
            KortexGripper {
                params,
                events: ec,
                requests: rp,
                state: LifecycleState::Unconfigured,
                position: 0.0,
                stamp: None,
                goal: None,
                next_id: 0,
                held_at: None,
                latched: None,
                stats: GripperStats::default(),
            },
            GripperLink {
                events: ep,
                requests: rc,
                events_dropped: 0,
            },
        )
    }

    /// Parameters.
    pub fn params(&self) -> &GripperParams {
        &self.params
    }
    /// Counters.
    pub fn stats(&self) -> GripperStats {
        self.stats
    }
    /// The latched fault.
    pub fn latched_fault(&self) -> Option<GripperError> {
        self.latched
    }

    fn fraction(&self, rad: f64) -> f64 {
        rad / self.params.closed_position_rad
    }

    fn latch(&mut self, e: GripperError) {
        if self.latched.is_none() {
            self.latched = Some(e);
        }
        self.held_at = None;
        self.cancel_goal();
    }

    fn current(&self, id: u32) -> bool {
        self.goal.is_some_and(|g| g.id == id)
    }

    fn on_position(&mut self, rad: f64) {
        self.position = self.fraction(rad);
        if let Some(h) = self.held_at {
            if self.position > h + self.params.slip_tolerance {
                self.held_at = None;
                self.stats.slips += 1;
            }
        }
    }

    fn on_event(&mut self, e: GripperEvent) {
        self.stats.events += 1;
        match e {
            GripperEvent::Position {
                stamp,
                position_rad,
            } => {
                if position_rad.is_finite() {
                    self.stamp = Some(self.stamp.map_or(stamp, |s| s.max(stamp)));
                    self.on_position(position_rad);
                }
            }
            GripperEvent::Accepted { id } => {
                if let Some(g) = self.goal.as_mut().filter(|g| g.id == id) {
                    if g.phase == Phase::Sent {
                        g.phase = Phase::Active;
                    }
                }
            }
            GripperEvent::Rejected { id } if self.current(id) => {
                // Terminal at the server: nothing to cancel.
                self.goal = None;
                self.latch(GripperError::Rejected { id })
            }
            GripperEvent::SendFailed { id } if self.current(id) => {
                self.latch(GripperError::SendFailed { id })
            }
            GripperEvent::Feedback {
                id, position_rad, ..
            } => {
                if self.current(id) && position_rad.is_finite() {
                    self.on_position(position_rad);
                }
            }
            GripperEvent::Result {
                id,
                outcome,
                position_rad,
                stalled,
                reached_goal,
            } => self.on_result(id, outcome, position_rad, stalled, reached_goal),
            // Rejected / SendFailed of a goal that is no longer current.
            _ => self.stats.stale_results += 1,
        }
    }

    fn on_result(&mut self, id: u32, outcome: GoalOutcome, rad: f64, stalled: bool, reached: bool) {
        let Some(g) = self.goal.filter(|g| g.id == id && g.phase != Phase::Done) else {
            self.stats.stale_results += 1;
            return;
        };
        if outcome != GoalOutcome::Succeeded {
            // Terminal at the server: nothing to cancel.
            self.goal = None;
        }
        match outcome {
            GoalOutcome::Aborted => self.latch(GripperError::Aborted {
                id,
                position_rad: rad,
                stalled,
            }),
            GoalOutcome::Canceled => self.latch(GripperError::Preempted { id }),
            GoalOutcome::Succeeded => {
                if rad.is_finite() {
                    self.position = self.fraction(rad);
                }
                let short = g.cmd.position - self.position;
                self.held_at = (stalled && !reached && short >= self.params.held_margin)
                    .then_some(self.position);
                self.goal = Some(Goal {
                    phase: Phase::Done,
                    ..g
                });
            }
        }
    }

    fn watchdogs(&mut self, now: Time) {
        let p = self.params;
        let age = self
            .stamp
            .map_or(Duration::MAX, |s| now.saturating_since(s));
        if age > p.state_timeout {
            self.latch(GripperError::Timeout {
                what: GripperTimeout::State,
                ms: p.state_timeout.as_millis() as u64,
            });
        }
        if let Some(g) = self.goal {
            let since = now.saturating_since(g.sent);
            let (limit, what) = match g.phase {
                Phase::Sent => (p.accept_timeout, GripperTimeout::Accept),
                Phase::Active => (p.goal_timeout, GripperTimeout::Goal),
                Phase::Done => return,
            };
            if since > limit {
                self.latch(GripperError::Timeout {
                    what,
                    ms: limit.as_millis() as u64,
                });
            }
        }
    }

    fn drain(&mut self) {
        while let Some(e) = self.events.dequeue() {
            self.on_event(e);
        }
    }

    /// Forget the goal, cancelling it at the server if it is still running.
    fn cancel_goal(&mut self) {
        if let Some(g) = self.goal.take() {
            if g.phase != Phase::Done
                && self
                    .requests
                    .enqueue(GripperRequest::Cancel { id: g.id })
                    .is_err()
            {
                self.stats.cancels_dropped += 1;
            }
        }
    }
}

impl ErrorType for KortexGripper {
    type Error = GripperError;
}

impl Lifecycle for KortexGripper {
    fn lifecycle_state(&self) -> LifecycleState {
        self.state
    }
    fn configure(&mut self, _clock: &mut dyn Clock) -> Result<(), GripperError> {
        self.state = self.state.check(Transition::Configure)?;
        Ok(())
    }
    fn activate(&mut self, clock: &mut dyn Clock) -> Result<(), GripperError> {
        let next = self.state.check(Transition::Activate)?;
        let deadline = clock.now() + self.params.activate_timeout;
        loop {
            self.drain();
            let now = clock.now();
            if self
                .stamp
                .is_some_and(|s| now.saturating_since(s) <= self.params.state_timeout)
            {
                break;
            }
            if clock.now() >= deadline {
                return Err(GripperError::Timeout {
                    what: GripperTimeout::NoState,
                    ms: self.params.activate_timeout.as_millis() as u64,
                });
            }
            clock.sleep(Duration::from_millis(5));
        }
        // Nothing moves at activation; what the hand holds is not known (held = false).
        self.goal = None;
        self.held_at = None;
        self.latched = None;
        self.state = next;
        Ok(())
    }
    fn deactivate(&mut self, _clock: &mut dyn Clock) -> Result<(), GripperError> {
        let next = self.state.check(Transition::Deactivate)?;
        // Cancel: the controller holds the fingers where they are (an object stays held).
        self.cancel_goal();
        self.latched = None;
        self.state = next;
        Ok(())
    }
    fn shutdown(&mut self, _clock: &mut dyn Clock) -> Result<(), GripperError> {
        let next = self.state.check(Transition::Shutdown)?;
        self.cancel_goal();
        self.state = next;
        Ok(())
    }
}

impl Gripper for KortexGripper {
    fn read(&mut self, now: Time) -> Result<GripperState, GripperError> {
        self.state.check_active()?;
        self.drain();
        if self.latched.is_none() {
            self.watchdogs(now);
        }
        if let Some(e) = self.latched {
            return Err(e);
        }
        Ok(GripperState {
            position: self.position,
            target: self.goal.map_or(self.position, |g| g.cmd.position),
            moving: self.goal.is_some_and(|g| g.phase != Phase::Done),
            held: self.held_at.is_some(),
            stamp: self.stamp.unwrap_or(Time::ZERO),
        })
    }

    fn command(&mut self, now: Time, cmd: GripperCommand) -> Result<(), GripperError> {
        self.state.check_active()?;
        for (field, value) in [("position", cmd.position), ("max_effort", cmd.max_effort)] {
            if !(0.0..=1.0).contains(&value) {
                return Err(GripperError::OutOfRange { field, value });
            }
        }
        if let Some(e) = self.latched {
            return Err(e);
        }
        if self.goal.is_some_and(|g| g.cmd == cmd) {
            return Ok(());
        }
        let id = self.next_id.wrapping_add(1);
        let req = GripperRequest::Goal {
            id,
            position_rad: cmd.position * self.params.closed_position_rad,
            max_effort: cmd.max_effort * self.params.max_effort_full,
        };
        if self.requests.enqueue(req).is_err() {
            return Err(GripperError::SendFailed { id });
        }
        self.next_id = id;
        self.stats.goals += 1;
        // Opening past the holding position releases the object.
        if self
            .held_at
            .is_some_and(|h| cmd.position < h - self.params.held_margin)
        {
            self.held_at = None;
        }
        self.goal = Some(Goal {
            id,
            cmd,
            sent: now,
            phase: Phase::Sent,
        });
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::SimClock;

    const CLOSED: f64 = 0.81;

    fn params() -> GripperParams {
        GripperParams::from_config(&crate::config::tests::deployed().gripper)
    }

    /// An active driver with one finger position received.
    fn active() -> (KortexGripper, GripperLink, SimClock) {
        let (mut g, mut link) = KortexGripper::new(params());
        let mut clock = SimClock::default();
        g.configure(&mut clock).unwrap();
        link.push_event(GripperEvent::Position {
            stamp: clock.now(),
            position_rad: 0.0,
        });
        g.activate(&mut clock).unwrap();
        (g, link, clock)
    }

    fn goal(link: &mut GripperLink) -> (u32, f64) {
        match link.pop_request() {
            Some(GripperRequest::Goal {
                id, position_rad, ..
            }) => (id, position_rad),
            r => panic!("expected a goal, got {r:?}"),
        }
    }

    fn at(clock: &mut SimClock, link: &mut GripperLink, ms: u64, rad: f64) {
        clock.advance(Duration::from_millis(ms));
        link.push_event(GripperEvent::Position {
            stamp: clock.now(),
            position_rad: rad,
        });
    }

    const CLOSE: GripperCommand = GripperCommand {
        position: 1.0,
        max_effort: 0.5,
    };

    #[test]
    fn lifecycle_transitions() {
        let (mut g, mut link) = KortexGripper::new(params());
        let mut clock = SimClock::default();
        let kind = |e: GripperError| e.kind();
        assert_eq!(g.read(clock.now()).map_err(kind), Err(ErrorKind::NotActive));
        assert_eq!(
            g.activate(&mut clock).map_err(kind),
            Err(ErrorKind::InvalidTransition)
        );
        g.configure(&mut clock).unwrap();
        assert_eq!(g.lifecycle_state(), LifecycleState::Inactive);
        assert_eq!(
            g.command(clock.now(), CLOSE).map_err(kind),
            Err(ErrorKind::NotActive)
        );
        // No finger position: activation times out (and stays Inactive).
        assert_eq!(
            g.activate(&mut clock).map_err(kind),
            Err(ErrorKind::Timeout)
        );
        assert!(clock.now().secs_since(Time::ZERO) >= 2.0);
        assert_eq!(g.lifecycle_state(), LifecycleState::Inactive);
        link.push_event(GripperEvent::Position {
            stamp: clock.now(),
            position_rad: 0.405,
        });
        g.activate(&mut clock).unwrap();
        assert_eq!(g.lifecycle_state(), LifecycleState::Active);
        let s = g.read(clock.now()).unwrap();
        assert!((s.position - 0.5).abs() < 1e-12 && !s.held && !s.moving);
        assert_eq!(link.pop_request(), None, "activation moves nothing");
        assert_eq!(
            g.configure(&mut clock).map_err(kind),
            Err(ErrorKind::InvalidTransition)
        );
        g.command(clock.now(), CLOSE).unwrap();
        let (id, _) = goal(&mut link);
        // Deactivate cancels the running goal (the controller holds the fingers).
        g.deactivate(&mut clock).unwrap();
        assert_eq!(link.pop_request(), Some(GripperRequest::Cancel { id }));
        assert_eq!(g.lifecycle_state(), LifecycleState::Inactive);
        g.shutdown(&mut clock).unwrap();
        assert_eq!(g.lifecycle_state(), LifecycleState::Finalized);
        assert_eq!(
            g.shutdown(&mut clock).map_err(kind),
            Err(ErrorKind::InvalidTransition)
        );
        assert_eq!(
            g.activate(&mut clock).map_err(kind),
            Err(ErrorKind::InvalidTransition)
        );
    }

    #[test]
    fn closing_on_an_object_is_held_and_a_slip_releases_it() {
        let (mut g, mut link, mut clock) = active();
        g.command(clock.now(), CLOSE).unwrap();
        let (id, rad) = goal(&mut link);
        assert!((rad - CLOSED).abs() < 1e-12);
        // Repeating the command sends nothing.
        g.command(clock.now(), CLOSE).unwrap();
        assert_eq!(link.pop_request(), None);
        link.push_event(GripperEvent::Accepted { id });
        at(&mut clock, &mut link, 500, 0.3);
        let s = g.read(clock.now()).unwrap();
        assert!(s.moving && !s.held && s.target == 1.0);
        at(&mut clock, &mut link, 1000, 0.4);
        link.push_event(GripperEvent::Result {
            id,
            outcome: GoalOutcome::Succeeded,
            position_rad: 0.4,
            stalled: true,
            reached_goal: false,
        });
        let s = g.read(clock.now()).unwrap();
        assert!(s.held && !s.moving, "{s:?}");
        assert!((s.position - 0.4 / CLOSED).abs() < 1e-12);
        // Small creep is still held; closing slip_tolerance further is a slip.
        at(&mut clock, &mut link, 10, 0.4 + 0.02 * CLOSED);
        assert!(g.read(clock.now()).unwrap().held);
        at(&mut clock, &mut link, 10, 0.4 + 0.06 * CLOSED);
        assert!(!g.read(clock.now()).unwrap().held);
        assert_eq!(g.stats().slips, 1);
    }

    #[test]
    fn closing_fully_or_opening_is_not_held() {
        let (mut g, mut link, mut clock) = active();
        g.command(clock.now(), CLOSE).unwrap();
        let (id, _) = goal(&mut link);
        link.push_event(GripperEvent::Accepted { id });
        at(&mut clock, &mut link, 1400, CLOSED);
        link.push_event(GripperEvent::Result {
            id,
            outcome: GoalOutcome::Succeeded,
            position_rad: CLOSED - 0.005,
            stalled: false,
            reached_goal: true,
        });
        let s = g.read(clock.now()).unwrap();
        assert!(!s.held && !s.moving, "{s:?}");
        // Stalled but within held_margin of the target: the fingers met, nothing between.
        let half = GripperCommand {
            position: 0.5,
            max_effort: 0.5,
        };
        g.command(clock.now(), half).unwrap();
        let (id, _) = goal(&mut link);
        link.push_event(GripperEvent::Accepted { id });
        link.push_event(GripperEvent::Result {
            id,
            outcome: GoalOutcome::Succeeded,
            position_rad: 0.5 * CLOSED + 0.01,
            stalled: true,
            reached_goal: false,
        });
        at(&mut clock, &mut link, 10, 0.5 * CLOSED + 0.01);
        assert!(!g.read(clock.now()).unwrap().held);
    }

    #[test]
    fn opening_releases_a_held_object() {
        let (mut g, mut link, mut clock) = active();
        g.command(clock.now(), CLOSE).unwrap();
        let (id, _) = goal(&mut link);
        link.push_event(GripperEvent::Accepted { id });
        link.push_event(GripperEvent::Result {
            id,
            outcome: GoalOutcome::Succeeded,
            position_rad: 0.4,
            stalled: true,
            reached_goal: false,
        });
        at(&mut clock, &mut link, 10, 0.4);
        assert!(g.read(clock.now()).unwrap().held);
        g.command(
            clock.now(),
            GripperCommand {
                position: 0.0,
                max_effort: 0.5,
            },
        )
        .unwrap();
        assert!(!g.read(clock.now()).unwrap().held);
    }

    #[test]
    fn bad_commands_send_nothing() {
        let (mut g, mut link, clock) = active();
        for (p, e) in [
            (1.5, 0.5),
            (-0.1, 0.5),
            (f64::NAN, 0.5),
            (0.5, 2.0),
            (0.5, f64::INFINITY),
        ] {
            let r = g.command(
                clock.now(),
                GripperCommand {
                    position: p,
                    max_effort: e,
                },
            );
            assert_eq!(
                r.map_err(|e| e.kind()),
                Err(ErrorKind::OutOfRange),
                "{p} {e}"
            );
        }
        assert_eq!(link.pop_request(), None);
        assert!(
            g.latched_fault().is_none(),
            "a refused command is not a fault"
        );
    }

    #[test]
    fn an_aborted_goal_is_a_fault_that_drops_the_object() {
        let (mut g, mut link, mut clock) = active();
        g.command(clock.now(), CLOSE).unwrap();
        let (id, _) = goal(&mut link);
        link.push_event(GripperEvent::Accepted { id });
        link.push_event(GripperEvent::Result {
            id,
            outcome: GoalOutcome::Succeeded,
            position_rad: 0.4,
            stalled: true,
            reached_goal: false,
        });
        at(&mut clock, &mut link, 10, 0.4);
        assert!(g.read(clock.now()).unwrap().held);
        // Squeeze harder: a new goal; the server aborts it.
        g.command(
            clock.now(),
            GripperCommand {
                position: 1.0,
                max_effort: 1.0,
            },
        )
        .unwrap();
        let (id2, _) = goal(&mut link);
        link.push_event(GripperEvent::Accepted { id: id2 });
        link.push_event(GripperEvent::Result {
            id: id2,
            outcome: GoalOutcome::Aborted,
            position_rad: 0.4,
            stalled: false,
            reached_goal: false,
        });
        let e = g.read(clock.now()).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::DeviceFault);
        assert!(
            matches!(e, GripperError::Aborted { id, .. } if id == id2),
            "{e}"
        );
        // Latched: commands and reads fail until a deactivate/activate cycle.
        assert_eq!(g.command(clock.now(), CLOSE).unwrap_err(), e);
        at(&mut clock, &mut link, 10, 0.4);
        assert_eq!(g.read(clock.now()).unwrap_err(), e);
        g.deactivate(&mut clock).unwrap();
        g.activate(&mut clock).unwrap();
        let s = g.read(clock.now()).unwrap();
        assert!(!s.held, "held is unknown after a fault: {s:?}");
    }

    #[test]
    fn rejected_preempted_and_stale_results() {
        let (mut g, mut link, mut clock) = active();
        g.command(clock.now(), CLOSE).unwrap();
        let (id1, _) = goal(&mut link);
        let open = GripperCommand {
            position: 0.0,
            max_effort: 0.5,
        };
        g.command(clock.now(), open).unwrap();
        let (id2, _) = goal(&mut link);
        // The server cancels the older goal when the newer one arrives: not a fault.
        link.push_event(GripperEvent::Result {
            id: id1,
            outcome: GoalOutcome::Canceled,
            position_rad: 0.1,
            stalled: false,
            reached_goal: false,
        });
        link.push_event(GripperEvent::Accepted { id: id2 });
        at(&mut clock, &mut link, 10, 0.1);
        assert!(g.read(clock.now()).is_ok());
        assert_eq!(g.stats().stale_results, 1);
        // Our current goal canceled by someone else is a fault.
        link.push_event(GripperEvent::Result {
            id: id2,
            outcome: GoalOutcome::Canceled,
            position_rad: 0.1,
            stalled: false,
            reached_goal: false,
        });
        assert_eq!(
            g.read(clock.now()).unwrap_err(),
            GripperError::Preempted { id: id2 }
        );
        g.deactivate(&mut clock).unwrap();
        g.activate(&mut clock).unwrap();
        g.command(clock.now(), CLOSE).unwrap();
        let (id3, _) = goal(&mut link);
        link.push_event(GripperEvent::Rejected { id: id3 });
        let e = g.read(clock.now()).unwrap_err();
        assert_eq!(e, GripperError::Rejected { id: id3 });
        assert_eq!(e.kind(), ErrorKind::DeviceFault);
    }

    #[test]
    fn timeouts_no_server_slow_goal_stale_state() {
        let p = params();
        let (mut g, mut link, mut clock) = active();
        g.command(clock.now(), CLOSE).unwrap();
        let (id, _) = goal(&mut link);
        // Positions keep coming, but nobody answers the goal.
        for _ in 0..(p.accept_timeout.as_millis() / 10) {
            at(&mut clock, &mut link, 10, 0.0);
            assert!(g.read(clock.now()).is_ok());
        }
        at(&mut clock, &mut link, 20, 0.0);
        let e = g.read(clock.now()).unwrap_err();
        assert!(
            matches!(
                e,
                GripperError::Timeout {
                    what: GripperTimeout::Accept,
                    ..
                }
            ),
            "{e}"
        );
        // The fault cancels the goal at the server.
        assert_eq!(link.pop_request(), Some(GripperRequest::Cancel { id }));

        g.deactivate(&mut clock).unwrap();
        g.activate(&mut clock).unwrap();
        g.command(clock.now(), CLOSE).unwrap();
        let (id, _) = goal(&mut link);
        link.push_event(GripperEvent::Accepted { id });
        let t0 = clock.now();
        let e = loop {
            at(&mut clock, &mut link, 10, 0.2);
            if let Err(e) = g.read(clock.now()) {
                break e;
            }
        };
        let waited = clock.now().secs_since(t0);
        assert!(
            matches!(
                e,
                GripperError::Timeout {
                    what: GripperTimeout::Goal,
                    ..
                }
            ),
            "{e}"
        );
        assert!(
            (waited - p.goal_timeout.as_secs_f64()).abs() < 0.02,
            "{waited}"
        );

        g.deactivate(&mut clock).unwrap();
        g.activate(&mut clock).unwrap();
        at(&mut clock, &mut link, 10, 0.2);
        assert!(g.read(clock.now()).is_ok());
        clock.advance(p.state_timeout + Duration::from_millis(10));
        let e = g.read(clock.now()).unwrap_err();
        assert!(
            matches!(
                e,
                GripperError::Timeout {
                    what: GripperTimeout::State,
                    ..
                }
            ),
            "{e}"
        );
        assert_eq!(e.kind(), ErrorKind::Timeout);
    }
}
