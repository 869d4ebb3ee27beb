//! The gripper in the real-time loop (`rgf_controller::rt::gripper`), over the mock HAL and
//! the mock gripper (the real Kortex driver over a simulated GripperActionController):
//!
//! - a close request reaches the driver through the loop body and the hand ends holding;
//! - a gripper fault stops the loop (`gripper: …`), with the controlled stop's ramp inside
//!   the acceleration limits, exactly as a base or arm fault does;
//! - while the e-stop is asserted a request is refused and never reaches the hand, and is
//!   not carried out after the resume (negative case: the same request, no e-stop, closes);
//! - an e-stop during a close stops the fingers where they are (negative case: without it
//!   they go on closing).

use rgf_controller::rt::{
    loop_body, Controller, GripperRequest, Input, Mode, ObstacleSet, OperatorCommand, Source,
    Subgoal,
};
use rgf_hal::mock::gripper::MockGripper;
use rgf_hal::mock::MockRobot;
use rgf_hal::{Clock, GripperCommand, Lifecycle, SimClock, Time};
use rgf_system_tests::{active_gripper, setup};
use std::time::Duration;

const CLOSE: GripperCommand = GripperCommand {
    position: 1.0,
    max_effort: 0.5,
};

struct Rig {
    ctrl: Controller,
    hw: MockRobot,
    gripper: MockGripper,
    t0: Time,
    k: u64,
    /// Every command written, per tick.
    commands: Vec<[f64; 9]>,
    held: Vec<bool>,
}

impl Rig {
    fn new() -> Self {
        let s = setup();
        let mut hw = MockRobot::from_config(&s.hal);
        let mut clock = SimClock::default();
        hw.configure(&mut clock).unwrap();
        hw.activate(&mut clock).unwrap();
        let mut gripper = active_gripper(&s, &mut clock);
        gripper.set_object(Some(0.04));
        Rig {
            ctrl: s.controller(),
            hw,
            gripper,
            t0: clock.now(),
            k: 0,
            commands: Vec::new(),
            held: Vec::new(),
        }
    }

    fn now(&self) -> Time {
        self.t0 + Duration::from_millis(40 * self.k)
    }

    /// One 25 Hz tick toward a fixed subgoal, with `extra` inputs.
    fn tick(&mut self, extra: Vec<Input>) {
        let now = self.now();
        let mut inputs = vec![
            Input::Subgoal(Subgoal::at(self.k + 1, now, 0.5, [1.0, 0.4, 0.6])),
            Input::Obstacles(ObstacleSet {
                source: Source::Perception,
                stamp: now,
                obstacles: heapless::Vec::new(),
            }),
        ];
        inputs.extend(extra);
        let mut it = inputs.into_iter();
        let out = loop_body(
            &mut self.ctrl,
            &mut self.hw,
            &mut self.gripper,
            now,
            &mut || it.next(),
        );
        self.commands.push(out.command);
        self.held.push(out.gripper.is_ok_and(|g| g.held));
        self.k += 1;
    }

    /// The hand's measured position (stroke fraction) this tick.
    fn hand(&mut self) -> f64 {
        self.ctrl.gripper.state().map_or(f64::NAN, |g| g.position)
    }

    fn request(&self, seq: u64, command: GripperCommand) -> Input {
        Input::Gripper(GripperRequest {
            seq,
            stamp: self.now(),
            command,
        })
    }
}

#[test]
fn a_close_request_closes_the_hand_and_a_gripper_fault_stops_the_loop() {
    let mut r = Rig::new();
    for _ in 0..10 {
        r.tick(vec![]);
    }
    let close = r.request(1, CLOSE);
    r.tick(vec![close]);
    for _ in 0..75 {
        r.tick(vec![]);
    }
    assert!(*r.held.last().unwrap(), "the hand holds its object");
    assert_eq!(r.ctrl.gripper.stats.commanded, 1);
    assert_eq!(r.ctrl.mode(), Mode::Running, "{:?}", r.ctrl.stop_reason());
    // A squeeze goal runs when the gripper faults.
    let squeeze = r.request(
        2,
        GripperCommand {
            position: 1.0,
            max_effort: 1.0,
        },
    );
    r.tick(vec![squeeze]);
    r.tick(vec![]);
    let before = r.commands.len();
    r.gripper.inject_fault();
    for _ in 0..100 {
        r.tick(vec![]);
        if r.ctrl.is_stopped() {
            break;
        }
    }
    let why = r.ctrl.stop_reason().expect("the loop stops").to_string();
    assert!(why.starts_with("gripper:"), "{why}");
    assert!(r.ctrl.is_stopped(), "stopped within 4 s");
    assert!(!r.held.last().unwrap(), "a faulted hand holds nothing");
    // The stop ramps: no joint's command changes faster than its acceleration limit.
    let s = setup();
    let a = s.model.acceleration_limit();
    for w in r.commands[before - 1..].windows(2) {
        for j in 0..9 {
            let rate = (w[1][j] - w[0][j]).abs() / 0.04;
            assert!(
                rate <= a[j] * 1.000001 + 1e-9,
                "joint {j}: {rate} > {}",
                a[j]
            );
        }
    }
}

#[test]
fn a_request_while_the_estop_is_asserted_never_reaches_the_hand() {
    let estop = |on: bool, at: Time| Input::Operator {
        at,
        command: OperatorCommand::Estop(on),
    };
    let mut r = Rig::new();
    for _ in 0..5 {
        r.tick(vec![]);
    }
    let e = estop(true, r.now());
    r.tick(vec![e]);
    let close = r.request(1, CLOSE);
    r.tick(vec![close]);
    for _ in 0..25 {
        r.tick(vec![]);
    }
    let (e, resume) = (
        estop(false, r.now()),
        Input::Operator {
            at: r.now(),
            command: OperatorCommand::Resume,
        },
    );
    r.tick(vec![e, resume]);
    for _ in 0..75 {
        r.tick(vec![]);
    }
    assert_eq!(r.ctrl.gripper.stats.refused_stopped, 1);
    assert_eq!(r.ctrl.gripper.stats.commanded, 0);
    assert!(r.held.iter().all(|h| !h), "the hand closed");

    // Negative case: the same request without the e-stop closes the hand.
    let mut r = Rig::new();
    for _ in 0..6 {
        r.tick(vec![]);
    }
    let close = r.request(1, CLOSE);
    r.tick(vec![close]);
    for _ in 0..75 {
        r.tick(vec![]);
    }
    assert_eq!(r.ctrl.gripper.stats.commanded, 1);
    assert!(*r.held.last().unwrap());
}

#[test]
fn an_estop_during_a_close_stops_the_fingers_where_they_are() {
    let run = |estop: bool| {
        let mut r = Rig::new();
        r.gripper.set_object(None);
        for _ in 0..5 {
            r.tick(vec![]);
        }
        let close = r.request(1, CLOSE);
        r.tick(vec![close]);
        for _ in 0..10 {
            r.tick(vec![]);
        }
        if estop {
            let e = Input::Operator {
                at: r.now(),
                command: OperatorCommand::Estop(true),
            };
            r.tick(vec![e]);
        }
        // Latency of the cancel and the last finger states: a few ticks.
        for _ in 0..5 {
            r.tick(vec![]);
        }
        let at = r.hand();
        for _ in 0..25 {
            r.tick(vec![]);
        }
        (at, r.hand(), r.ctrl.gripper.stats.stopped)
    };
    let (at, end, stopped) = run(true);
    println!("e-stop: {at:.3} -> {end:.3}");
    assert!(at > 0.1 && at < 0.8, "closing when the e-stop came: {at}");
    assert!(
        (end - at).abs() < 0.01,
        "the fingers moved on: {at} -> {end}"
    );
    assert_eq!(stopped, 1);
    let (at, end, stopped) = run(false);
    assert!(
        end > at + 0.2,
        "without the e-stop the fingers close on: {at} -> {end}"
    );
    assert_eq!(stopped, 0);
}
