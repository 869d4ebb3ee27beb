//! The gripper in the real-time loop.
//!
//! The task layer (on the planner side, which knows the objects) asks for a gripper
//! position and effort with a [`GripperRequest`]; the bridge hands it to the loop as
//! [`Input::Gripper`](super::Input). Each tick, after the 9-DoF command is written, the loop
//! gives the gripper driver the newest accepted request and reads its state
//! ([`GripperLane::pass`], called by [`super::loop_body`]). Commanding never blocks: the
//! driver only enqueues (for the Gen3 Lite, [`rgf_hal::gripper::KortexGripper`], whose
//! `GripperCommand` action client runs on the controller's ROS 2 thread).
//!
//! Rules:
//! - A request is checked like a subgoal: finite, position and effort in [0, 1], sequence
//!   numbers increasing, not older than `input.max_age_s`. A bad one is counted and dropped.
//! - While the operator has halted the robot, it is paused, or it is stopping, requests are
//!   refused (counted) and one accepted but not yet handed over is dropped, and a motion
//!   already running is stopped once (`Gripper::stop`: the fingers stay where they are): an
//!   e-stop neither opens nor closes the hand, and a request from before the halt is not
//!   carried out on resume. What the hand holds stays held through any stop.
//! - A driver error from `command` or `read` (a latched gripper fault: a goal aborted or
//!   refused, a server that stopped answering, a slipping object) starts the controlled stop
//!   ([`super::StopReason::Gripper`]), as a base or arm error does: what the hand held must be
//!   taken as dropped, and a person decides what happens next.
//!
//! Allocation-free: the lane is a few `Copy` values.

use super::input::{InputLimits, Rejection};
use rgf_hal::{ErrorKind, Gripper, GripperCommand, GripperState, Time};

/// A gripper position and effort the task layer asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GripperRequest {
    /// Sequence number; must increase.
    pub seq: u64,
    /// When it was sent (loop clock).
    pub stamp: Time,
    /// What to command.
    pub command: GripperCommand,
}

/// Checks a request against the input limits and the last accepted sequence number.
pub fn check_gripper_request(
    r: &GripperRequest,
    now: Time,
    last_seq: Option<u64>,
    lim: &InputLimits,
) -> Result<(), Rejection> {
    let c = r.command;
    if !c.position.is_finite() || !c.max_effort.is_finite() {
        return Err(Rejection::NonFinite);
    }
    if !(0.0..=1.0).contains(&c.position) || !(0.0..=1.0).contains(&c.max_effort) {
        return Err(Rejection::OutOfRange);
    }
    if last_seq.is_some_and(|l| r.seq <= l) {
        return Err(Rejection::OutOfOrder);
    }
    if now.secs_since(r.stamp) > lim.max_age_s {
        return Err(Rejection::Stale);
    }
    Ok(())
}

/// Counters of the gripper lane.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct GripperStats {
    /// Requests accepted.
    pub accepted: u64,
    /// Requests refused by [`check_gripper_request`].
    pub rejected: u64,
    /// Requests refused because the robot was halted, paused or stopping.
    pub refused_stopped: u64,
    /// Commands handed to the driver (a new request each).
    pub commanded: u64,
    /// Motions stopped because the robot was halted, paused or stopping.
    pub stopped: u64,
}

/// The loop's side of the gripper: the newest accepted request, not yet handed to the
/// driver, and the last state read.
#[derive(Debug, Clone, Copy, Default)]
pub struct GripperLane {
    pending: Option<GripperCommand>,
    last_seq: Option<u64>,
    /// The running motion was stopped for the current halt.
    stopped: bool,
    state: Option<GripperState>,
    /// Counters.
    pub stats: GripperStats,
}

impl GripperLane {
    /// Takes a request in: `open` is whether the loop may move the hand now (not halted,
    /// paused or stopping).
    pub fn accept(&mut self, r: &GripperRequest, now: Time, lim: &InputLimits, open: bool) {
        if !open {
            self.stats.refused_stopped += 1;
            return;
        }
        match check_gripper_request(r, now, self.last_seq, lim) {
            Ok(()) => {
                self.last_seq = Some(r.seq);
                self.pending = Some(r.command);
                self.stats.accepted += 1;
            }
            Err(_) => self.stats.rejected += 1,
        }
    }

    /// Forgets a request not yet handed over (the robot was halted or began to stop).
    fn drop_pending(&mut self) {
        if self.pending.take().is_some() {
            self.stats.refused_stopped += 1;
        }
    }

    /// One tick: the pending command to the driver — or, once per halt (`halted`: halted,
    /// paused or stopping), a stop of the running motion — then its state. `Err`: the
    /// driver's error kind (a latched fault); the caller stops the loop.
    pub fn pass<G: Gripper>(
        &mut self,
        g: &mut G,
        now: Time,
        halted: bool,
    ) -> Result<GripperState, ErrorKind> {
        let r = self
            .stop_if(g, now, halted)
            .and_then(|()| self.command_and_read(g, now));
        // After a driver error nothing is known of the hand (what it held counts as
        // dropped): no last state.
        self.state = r.ok();
        r
    }

    fn stop_if<G: Gripper>(&mut self, g: &mut G, now: Time, halted: bool) -> Result<(), ErrorKind> {
        if !halted {
            self.stopped = false;
            return Ok(());
        }
        self.drop_pending();
        if !self.stopped {
            g.stop(now).map_err(|e| rgf_hal::Error::kind(&e))?;
            self.stopped = true;
            self.stats.stopped += 1;
        }
        Ok(())
    }

    fn command_and_read<G: Gripper>(
        &mut self,
        g: &mut G,
        now: Time,
    ) -> Result<GripperState, ErrorKind> {
        if let Some(cmd) = self.pending.take() {
            g.command(now, cmd).map_err(|e| rgf_hal::Error::kind(&e))?;
            self.stats.commanded += 1;
        }
        g.read(now).map_err(|e| rgf_hal::Error::kind(&e))
    }

    /// The last state read (`None`: never read, or the last pass failed).
    pub fn state(&self) -> Option<GripperState> {
        self.state
    }

    /// The last accepted request's sequence number.
    pub fn last_seq(&self) -> Option<u64> {
        self.last_seq
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rgf_hal::mock::gripper::MockGripper;
    use rgf_hal::time::SimClock;
    use rgf_hal::{Clock, Lifecycle};

    fn lim() -> InputLimits {
        InputLimits {
            workspace_min: [-10.0, -10.0, 0.0],
            workspace_max: [10.0, 10.0, 1.6],
            max_age_s: 0.5,
        }
    }

    fn req(seq: u64, at: f64, position: f64, max_effort: f64) -> GripperRequest {
        GripperRequest {
            seq,
            stamp: Time::from_secs_f64(at),
            command: GripperCommand {
                position,
                max_effort,
            },
        }
    }

    #[test]
    fn refuses_each_kind_of_bad_request() {
        let now = Time::from_secs_f64(10.0);
        let l = lim();
        assert_eq!(
            check_gripper_request(&req(2, 10.0, 1.0, 0.5), now, Some(1), &l),
            Ok(())
        );
        for (r, why) in [
            (req(2, 10.0, f64::NAN, 0.5), Rejection::NonFinite),
            (req(2, 10.0, 1.0, f64::INFINITY), Rejection::NonFinite),
            (req(2, 10.0, 1.2, 0.5), Rejection::OutOfRange),
            (req(2, 10.0, 1.0, -0.1), Rejection::OutOfRange),
            (req(1, 10.0, 1.0, 0.5), Rejection::OutOfOrder),
            (req(2, 9.0, 1.0, 0.5), Rejection::Stale),
        ] {
            assert_eq!(check_gripper_request(&r, now, Some(1), &l), Err(why));
        }
    }

    /// Closing on an object through the real driver: the lane hands over each request once,
    /// the hand ends holding; a refused request (closed lane) never reaches the driver.
    #[test]
    fn closes_on_an_object_and_refuses_while_stopped() {
        let cfg = rgf_hal::config::HalConfig::load(
            concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/hal.toml"),
            &rgf_hal::config::ModelLimits::dinova(),
        )
        .unwrap();
        let mut g = MockGripper::from_config(&cfg);
        let mut clock = SimClock::default();
        g.configure(&mut clock).unwrap();
        g.activate(&mut clock).unwrap();
        g.set_object(Some(0.04));
        let mut lane = GripperLane::default();
        let t0 = clock.now().secs_since(Time::ZERO);
        lane.accept(&req(1, t0, 1.0, 0.5), clock.now(), &lim(), false);
        assert_eq!(lane.stats.refused_stopped, 1);
        let mut held = false;
        for k in 0..100 {
            let now = clock.now();
            if k == 0 {
                lane.accept(&req(2, t0, 1.0, 0.5), now, &lim(), true);
            }
            let s = lane.pass(&mut g, now, false).unwrap();
            held |= s.held;
            clock.sleep_until(now + core::time::Duration::from_millis(40));
        }
        assert!(held, "the hand holds the object");
        assert_eq!((lane.stats.accepted, lane.stats.commanded), (1, 1));
        // A fault while a squeeze goal runs: a pass reports it.
        let now = clock.now();
        let t = now.secs_since(Time::ZERO);
        lane.accept(&req(3, t, 1.0, 1.0), now, &lim(), true);
        lane.pass(&mut g, now, false).unwrap();
        clock.sleep_until(now + core::time::Duration::from_millis(40));
        lane.pass(&mut g, clock.now(), false).unwrap();
        g.inject_fault();
        let mut err = None;
        for _ in 0..50 {
            let now = clock.now();
            if let Err(k) = lane.pass(&mut g, now, false) {
                err = Some(k);
                break;
            }
            clock.sleep_until(now + core::time::Duration::from_millis(40));
        }
        assert!(err.is_some(), "a gripper fault reaches the loop");
        assert_eq!(lane.state(), None, "no stale state after the fault");
    }
}
