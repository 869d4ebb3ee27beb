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
//! (`rgf_ros::gripper`): it sends goals, waits for the goal and result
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

mod link;
use crate::time::{Clock, Time};
use crate::traits::{
    ErrorType, Gripper, GripperCommand, GripperState, Lifecycle, LifecycleState, StateError,
    Transition,
};
pub use link::{
    GoalOutcome, GripperEvent, GripperLink, GripperRequest, EVENT_QUEUE, REQUEST_QUEUE,
};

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

    fn stop(&mut self, _now: Time) -> Result<(), GripperError> {
        self.state.check_active()?;
        // Cancel: the controller holds the fingers where they are.
        self.cancel_goal();
        Ok(())
    }
}

/// The gripper `hal.toml`'s `gripper.driver` names, as one type for the loop: the Gen3
/// Lite's through ros2_kortex, or the simulated one (the mock robot, or a robot driven
/// without its gripper).
#[derive(Debug)]
pub enum ConfiguredGripper {
    /// `driver = "kortex"` (its link is served by the controller's ROS 2 thread).
    Kortex(KortexGripper),
    /// `driver = "mock"`, or the mock robot.
    Mock(Box<crate::mock::gripper::MockGripper>),
}

impl ErrorType for ConfiguredGripper {
    type Error = GripperError;
}

impl Lifecycle for ConfiguredGripper {
    fn lifecycle_state(&self) -> LifecycleState {
        match self {
            Self::Kortex(g) => g.lifecycle_state(),
            Self::Mock(g) => g.lifecycle_state(),
        }
    }
    fn configure(&mut self, clock: &mut dyn Clock) -> Result<(), GripperError> {
        match self {
            Self::Kortex(g) => g.configure(clock),
            Self::Mock(g) => g.configure(clock),
        }
    }
    fn activate(&mut self, clock: &mut dyn Clock) -> Result<(), GripperError> {
        match self {
            Self::Kortex(g) => g.activate(clock),
            Self::Mock(g) => g.activate(clock),
        }
    }
    fn deactivate(&mut self, clock: &mut dyn Clock) -> Result<(), GripperError> {
        match self {
            Self::Kortex(g) => g.deactivate(clock),
            Self::Mock(g) => g.deactivate(clock),
        }
    }
    fn shutdown(&mut self, clock: &mut dyn Clock) -> Result<(), GripperError> {
        match self {
            Self::Kortex(g) => g.shutdown(clock),
            Self::Mock(g) => g.shutdown(clock),
        }
    }
}

impl Gripper for ConfiguredGripper {
    fn read(&mut self, now: Time) -> Result<GripperState, GripperError> {
        match self {
            Self::Kortex(g) => g.read(now),
            Self::Mock(g) => g.read(now),
        }
    }
    fn command(&mut self, now: Time, cmd: GripperCommand) -> Result<(), GripperError> {
        match self {
            Self::Kortex(g) => g.command(now, cmd),
            Self::Mock(g) => g.command(now, cmd),
        }
    }
    fn stop(&mut self, now: Time) -> Result<(), GripperError> {
        match self {
            Self::Kortex(g) => g.stop(now),
            Self::Mock(g) => g.stop(now),
        }
    }
}

#[cfg(test)]
mod tests;
