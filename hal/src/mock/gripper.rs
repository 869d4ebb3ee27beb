//! The mock gripper: the real [`KortexGripper`] driver over a [`SimGripper`], a simulated
//! ros2_kortex `GripperActionController` (position interface, `allow_stalling: true`) and
//! its two fingers, so the mock's goals, results, stalls and faults travel through the same
//! driver logic as on the robot.
//!
//! The fingers move at `speed_rad_s` toward the goal. An object of width `w` between them
//! (set by the simulator or a test, [`MockGripper::set_object`]) stops them at the stroke
//! fraction `1 − w / open_width_m`; after `stall_timeout_s` without moving the goal succeeds
//! `stalled` and the driver reports the object held. Without an object the fingers close
//! fully (`reached_goal`, not held). [`MockGripper::inject_fault`] aborts the running goal,
//! drops the object and refuses goals until [`MockGripper::clear_fault`]. Time is simulated
//! and nothing is random: a run repeats exactly.

use core::time::Duration;

use heapless::Deque;

use crate::config::{GripperConfig, MockGripperConfig};
use crate::gripper::{
    GoalOutcome, GripperError, GripperEvent, GripperLink, GripperParams, GripperRequest,
    KortexGripper,
};
use crate::time::{Clock, Time};
use crate::traits::{ErrorType, Gripper, GripperCommand, GripperState, Lifecycle, LifecycleState};

#[derive(Debug, Clone, Copy)]
struct SimGoal {
    id: u32,
    target: f64,
    last_move: Time,
}

/// A simulated `GripperActionController` and its fingers, on the non-RT end of the driver.
#[derive(Debug)]
pub struct SimGripper {
    link: GripperLink,
    p: MockGripperConfig,
    closed_rad: f64,
    /// Finger joint angle, rad.
    q: f64,
    v: f64,
    goal: Option<SimGoal>,
    object: Option<f64>,
    faulted: bool,
    drops: u64,
    inbox: Deque<(Time, GripperRequest), 16>,
    outbox: Deque<(Time, GripperEvent), 64>,
    t: Time,
    next_pub: Time,
}

impl SimGripper {
    /// A simulated gripper at `p.initial_position`, serving `link`; `closed_rad` is
    /// hal.toml's `gripper.closed_position_rad` (the stroke).
    pub fn new(link: GripperLink, p: MockGripperConfig, closed_rad: f64) -> Self {
        let mut s = SimGripper {
            link,
            q: p.initial_position * closed_rad,
            v: 0.0,
            p,
            closed_rad,
            goal: None,
            object: None,
            faulted: false,
            drops: 0,
            inbox: Deque::new(),
            outbox: Deque::new(),
            t: Time::ZERO,
            next_pub: Time::ZERO,
        };
        // The position the ROS 2 side holds before the loop starts.
        let first = GripperEvent::Position {
            stamp: Time::ZERO,
            position_rad: s.q,
        };
        s.link.push_event(first);
        s
    }

    /// The finger joint angle, rad.
    pub fn position_rad(&self) -> f64 {
        self.q
    }
    /// The object between the fingers (width, m).
    pub fn object(&self) -> Option<f64> {
        self.object
    }
    /// Put an object of `width_m` between the fingers (`None`: take it away).
    pub fn set_object(&mut self, width_m: Option<f64>) {
        self.object = width_m;
    }
    /// True while the fingers grip the object (closed onto it, not opened since).
    pub fn gripping(&self) -> bool {
        self.object
            .is_some_and(|w| self.q >= self.contact_rad(w) - 1e-9)
    }
    /// Objects dropped by a fault.
    pub fn drops(&self) -> u64 {
        self.drops
    }

    /// Where an object of width `w` stops the fingers, rad.
    fn contact_rad(&self, w: f64) -> f64 {
        (1.0 - w / self.p.open_width_m).clamp(0.0, 1.0) * self.closed_rad
    }

    fn send(&mut self, at: Time, e: GripperEvent) {
        let due = at + Duration::from_secs_f64(self.p.latency_s);
        if self.outbox.push_back((due, e)).is_err() {
            // Oldest first: a full outbox (a stalled reader) loses positions, like DDS.
            let _ = self.outbox.pop_front();
            let _ = self.outbox.push_back((due, e));
        }
    }

    fn finish(&mut self, at: Time, outcome: GoalOutcome, reached: bool, stalled: bool) {
        if let Some(g) = self.goal.take() {
            let e = GripperEvent::Result {
                id: g.id,
                outcome,
                position_rad: self.q,
                stalled,
                reached_goal: reached,
            };
            self.send(at, e);
        }
    }

    /// The fault: the running goal is aborted, the object falls out, goals are refused.
    pub fn inject_fault(&mut self) {
        let t = self.t;
        self.finish(t, GoalOutcome::Aborted, false, false);
        if self.object.take().is_some() {
            self.drops += 1;
        }
        self.faulted = true;
    }
    /// Accept goals again.
    pub fn clear_fault(&mut self) {
        self.faulted = false;
    }

    /// Take the driver's requests (the ROS 2 thread would send them now).
    pub fn collect(&mut self, now: Time) {
        let at = now + Duration::from_secs_f64(self.p.latency_s);
        while let Some(r) = self.link.pop_request() {
            // 16 in flight is far more than a driver sends between two steps.
            let _ = self.inbox.push_back((at, r));
        }
    }

    fn serve(&mut self, r: GripperRequest, t: Time) {
        match r {
            GripperRequest::Goal {
                id, position_rad, ..
            } => {
                if self.faulted {
                    self.send(t, GripperEvent::Rejected { id });
                    return;
                }
                // The controller preempts (cancels) the running goal, then executes.
                self.finish(t, GoalOutcome::Canceled, false, false);
                self.send(t, GripperEvent::Accepted { id });
                self.goal = Some(SimGoal {
                    id,
                    target: position_rad.clamp(0.0, self.closed_rad),
                    last_move: t,
                });
            }
            GripperRequest::Cancel { id } => {
                if self.goal.is_some_and(|g| g.id == id) {
                    self.finish(t, GoalOutcome::Canceled, false, false);
                }
            }
        }
    }

    fn check_goal(&mut self, t: Time) {
        let Some(g) = self.goal.as_mut() else {
            return;
        };
        if (g.target - self.q).abs() < self.p.goal_tolerance_rad {
            self.finish(t, GoalOutcome::Succeeded, true, false);
        } else if self.v.abs() > self.p.stall_velocity_rad_s {
            g.last_move = t;
        } else if t.secs_since(g.last_move) > self.p.stall_timeout_s {
            // allow_stalling: a stall is a success, reported stalled.
            self.finish(t, GoalOutcome::Succeeded, false, true);
        }
    }

    /// Advance the simulation to `now` (1 ms sub-steps).
    pub fn step(&mut self, now: Time) {
        while self.t < now {
            let h = now.saturating_since(self.t).min(Duration::from_millis(1));
            let t = self.t + h;
            while let Some((at, _)) = self.inbox.front() {
                if *at > t {
                    break;
                }
                let Some((_, r)) = self.inbox.pop_front() else {
                    break;
                };
                self.serve(r, t);
            }
            let dt = h.as_secs_f64();
            // Without a goal the controller holds the last command.
            let target = self.goal.map_or(self.q, |g| g.target);
            let step = (target - self.q).clamp(-self.p.speed_rad_s * dt, self.p.speed_rad_s * dt);
            let mut q = self.q + step;
            if let Some(w) = self.object {
                let c = self.contact_rad(w);
                if self.q <= c + 1e-12 && q > c {
                    q = c;
                }
            }
            self.v = (q - self.q) / dt;
            self.q = q;
            self.t = t;
            self.check_goal(t);
            if t >= self.next_pub {
                self.next_pub = t + Duration::from_secs_f64(self.p.state_period_s);
                let e = GripperEvent::Position {
                    stamp: t,
                    position_rad: self.q,
                };
                self.send(t, e);
            }
        }
        while let Some((due, e)) = self.outbox.front().copied() {
            if due > now {
                break;
            }
            let _ = self.outbox.pop_front();
            let e = match e {
                // Stamped on receipt, as the ROS 2 side does.
                GripperEvent::Position { position_rad, .. } => GripperEvent::Position {
                    stamp: due,
                    position_rad,
                },
                e => e,
            };
            self.link.push_event(e);
        }
    }
}

/// The mock gripper: [`KortexGripper`] over a [`SimGripper`].
#[derive(Debug)]
pub struct MockGripper {
    /// The real driver.
    pub driver: KortexGripper,
    /// The simulated controller and fingers.
    pub sim: SimGripper,
}

impl MockGripper {
    /// From validated `[gripper]` and `[mock.gripper]` sections.
    pub fn new(g: &GripperConfig, m: &MockGripperConfig) -> Self {
        let (driver, link) = KortexGripper::new(GripperParams::from_config(g));
        MockGripper {
            driver,
            sim: SimGripper::new(link, m.clone(), g.closed_position_rad),
        }
    }
    /// From a validated `hal.toml`.
    pub fn from_config(cfg: &crate::config::HalConfig) -> Self {
        Self::new(&cfg.gripper, &cfg.mock.gripper)
    }
    /// Put an object of `width_m` between the fingers (`None`: take it away).
    pub fn set_object(&mut self, width_m: Option<f64>) {
        self.sim.set_object(width_m);
    }
    /// Fault the simulated gripper (it drops what it holds).
    pub fn inject_fault(&mut self) {
        self.sim.inject_fault();
    }
    /// Clear the simulated fault (the driver stays latched until deactivated).
    pub fn clear_fault(&mut self) {
        self.sim.clear_fault();
    }
}

impl ErrorType for MockGripper {
    type Error = GripperError;
}

impl Lifecycle for MockGripper {
    fn lifecycle_state(&self) -> LifecycleState {
        self.driver.lifecycle_state()
    }
    fn configure(&mut self, clock: &mut dyn Clock) -> Result<(), GripperError> {
        self.driver.configure(clock)
    }
    fn activate(&mut self, clock: &mut dyn Clock) -> Result<(), GripperError> {
        self.sim.step(clock.now());
        self.driver.activate(clock)
    }
    fn deactivate(&mut self, clock: &mut dyn Clock) -> Result<(), GripperError> {
        let r = self.driver.deactivate(clock);
        self.sim.collect(clock.now());
        r
    }
    fn shutdown(&mut self, clock: &mut dyn Clock) -> Result<(), GripperError> {
        let r = self.driver.shutdown(clock);
        self.sim.collect(clock.now());
        r
    }
}

impl Gripper for MockGripper {
    fn read(&mut self, now: Time) -> Result<GripperState, GripperError> {
        self.sim.step(now);
        let r = self.driver.read(now);
        // A fault's cancel request goes out at once.
        self.sim.collect(now);
        r
    }
    fn command(&mut self, now: Time, cmd: GripperCommand) -> Result<(), GripperError> {
        let r = self.driver.command(now, cmd);
        self.sim.collect(now);
        r
    }
    fn stop(&mut self, now: Time) -> Result<(), GripperError> {
        let r = self.driver.stop(now);
        self.sim.collect(now);
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::{Error, ErrorKind};
    use crate::time::SimClock;

    const CLOSE: GripperCommand = GripperCommand {
        position: 1.0,
        max_effort: 0.5,
    };
    const OPEN: GripperCommand = GripperCommand {
        position: 0.0,
        max_effort: 0.5,
    };

    fn active() -> (MockGripper, SimClock) {
        let cfg = crate::config::tests::deployed();
        let mut g = MockGripper::from_config(&cfg);
        let mut clock = SimClock::default();
        g.configure(&mut clock).unwrap();
        g.activate(&mut clock).unwrap();
        (g, clock)
    }

    /// Ticks at 25 Hz until `done` or `max_s`; the states seen, and the time taken.
    fn run(
        g: &mut MockGripper,
        clock: &mut SimClock,
        max_s: f64,
        done: impl Fn(&GripperState) -> bool,
    ) -> (Result<GripperState, GripperError>, f64) {
        let t0 = clock.now();
        loop {
            clock.advance(Duration::from_millis(40));
            let r = g.read(clock.now());
            let t = clock.now().secs_since(t0);
            match &r {
                Ok(s) if !done(s) && t < max_s => {}
                _ => return (r, t),
            }
        }
    }

    #[test]
    fn closes_on_an_object_at_finite_speed_and_holds_it() {
        let (mut g, mut clock) = active();
        let cfg = crate::config::tests::deployed();
        let (w, open_w) = (0.04, cfg.mock.gripper.open_width_m);
        g.set_object(Some(w));
        g.command(clock.now(), CLOSE).unwrap();
        // Finite speed: after 0.2 s the fingers are far from closed.
        let (s, _) = run(&mut g, &mut clock, 0.2, |_| false);
        let s = s.unwrap();
        assert!(
            s.moving && !s.held && s.position > 0.05 && s.position < 0.25,
            "{s:?}"
        );
        let (s, t) = run(&mut g, &mut clock, 10.0, |s| !s.moving);
        let s = s.unwrap();
        let contact = 1.0 - w / open_w;
        assert!(s.held, "{s:?}");
        assert!(
            (s.position - contact).abs() < 1e-3,
            "{} vs {contact}",
            s.position
        );
        // Contact after contact·stroke/speed, then the 1 s stall timeout.
        let expect = contact * cfg.gripper.closed_position_rad / cfg.mock.gripper.speed_rad_s
            + cfg.mock.gripper.stall_timeout_s
            - 0.2;
        assert!(
            (t - expect).abs() < 0.1,
            "finished after {t:.2} s, expected {expect:.2}"
        );
        assert!(g.sim.gripping());
        // Repeated commands while holding change nothing.
        for _ in 0..10 {
            g.command(clock.now(), CLOSE).unwrap();
            clock.advance(Duration::from_millis(40));
            assert!(g.read(clock.now()).unwrap().held);
        }
        // Opening releases it.
        g.command(clock.now(), OPEN).unwrap();
        let (s, _) = run(&mut g, &mut clock, 5.0, |s| !s.moving);
        let s = s.unwrap();
        assert!(!s.held && s.position < 0.02, "{s:?}");
        assert!(!g.sim.gripping());
    }

    #[test]
    fn no_object_closes_fully_and_is_not_held() {
        let (mut g, mut clock) = active();
        g.command(clock.now(), CLOSE).unwrap();
        let (s, t) = run(&mut g, &mut clock, 10.0, |s| !s.moving);
        let s = s.unwrap();
        assert!(!s.held && s.position > 0.98, "{s:?}");
        // No stall: done at the stroke time, not after the stall timeout.
        assert!(t < 1.6, "{t}");
    }

    #[test]
    fn a_fault_drops_the_object_and_is_reported() {
        let (mut g, mut clock) = active();
        g.set_object(Some(0.03));
        g.command(clock.now(), CLOSE).unwrap();
        let (s, _) = run(&mut g, &mut clock, 10.0, |s| s.held);
        assert!(s.unwrap().held);
        // A squeeze goal is running when the gripper faults.
        g.command(
            clock.now(),
            GripperCommand {
                position: 1.0,
                max_effort: 1.0,
            },
        )
        .unwrap();
        clock.advance(Duration::from_millis(40));
        assert!(g.read(clock.now()).is_ok());
        g.inject_fault();
        let (r, _) = run(&mut g, &mut clock, 1.0, |_| false);
        let e = r.unwrap_err();
        assert_eq!(e.kind(), ErrorKind::DeviceFault, "{e}");
        assert_eq!(g.sim.drops(), 1);
        assert_eq!(g.sim.object(), None);
        // Reactivating after the fault: still refused while the device is faulted …
        g.deactivate(&mut clock).unwrap();
        g.activate(&mut clock).unwrap();
        let s = g.read(clock.now()).unwrap();
        assert!(!s.held, "{s:?}");
        g.command(clock.now(), CLOSE).unwrap();
        let (r, _) = run(&mut g, &mut clock, 1.0, |_| false);
        assert!(matches!(r, Err(GripperError::Rejected { .. })), "{r:?}");
        // … and closes fully, holding nothing, once cleared.
        g.clear_fault();
        g.deactivate(&mut clock).unwrap();
        g.activate(&mut clock).unwrap();
        g.command(clock.now(), CLOSE).unwrap();
        let (s, _) = run(&mut g, &mut clock, 10.0, |s| !s.moving);
        let s = s.unwrap();
        assert!(!s.held && s.position > 0.98, "{s:?}");
    }

    #[test]
    fn deterministic() {
        let trace = || {
            let (mut g, mut clock) = active();
            g.set_object(Some(0.05));
            g.command(clock.now(), CLOSE).unwrap();
            let mut v = Vec::new();
            for _ in 0..80 {
                clock.advance(Duration::from_millis(40));
                let s = g.read(clock.now()).unwrap();
                v.push((s.position.to_bits(), s.held, s.moving));
            }
            v
        };
        let a = trace();
        assert_eq!(a, trace());
        assert!(a.last().unwrap().1, "held at the end");
    }
}
