//! The real-time loop over the mock HAL on simulated time: tick count and overruns, the
//! subgoal watchdog, every fault kind ending in a controlled stop within the acceleration
//! limits, and input rejection.

use heapless::spsc::Queue;
use rgf_controller::rt::{
    run_loop, Controller, Input, LoopReport, Mode, ObstacleSet, RunOptions, Source, Subgoal,
};
use rgf_hal::can::CanFrame;
use rgf_hal::mock::Fault;
use rgf_hal::{world_to_body, Clock, Lifecycle, SimClock, Time};
use rgf_system_tests::{active_gripper, setup, Faulty};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

const GOAL: [f64; 3] = [1.0, 0.4, 0.6];

/// Runs the loop for `secs` of simulated time, feeding `GOAL` at 10 Hz until `feed_until`.
fn run(robot: &mut Faulty, secs: f64, feed_until: f64) -> (LoopReport, Controller, Vec<Mode>) {
    let s = setup();
    let mut ctrl = s.controller();
    let mut clock = SimClock::default();
    robot.configure(&mut clock).unwrap();
    robot.activate(&mut clock).unwrap();
    let mut q: Queue<Input, 16> = Queue::new();
    let (mut tx, mut rx) = q.split();
    let stop = AtomicBool::new(false);
    let start = clock.now();
    let mut seq = 0u64;
    let mut modes = Vec::new();
    let mut hook = |now: Time, c: &mut Controller| {
        modes.push(c.mode());
        if now.secs_since(start) < feed_until && seq.is_multiple_of(3) || seq == 0 {
            let _ = tx.enqueue(Input::Subgoal(Subgoal::at(seq + 1, now, 0.5, GOAL)));
            // Perception, as the command line does: an empty world.
            let _ = tx.enqueue(Input::Obstacles(ObstacleSet {
                source: Source::Perception,
                stamp: now,
                obstacles: heapless::Vec::new(),
            }));
        }
        seq += 1;
    };
    let opts = RunOptions {
        until: Some(start + Duration::from_secs_f64(secs)),
        stop: &stop,
        sim_time: true,
    };
    let mut gripper = active_gripper(&s, &mut clock);
    let rep = run_loop(
        &mut ctrl,
        robot,
        &mut gripper,
        &mut clock,
        &mut rx,
        None,
        &mut hook,
        &opts,
    );
    (rep, ctrl, modes)
}

#[test]
fn sixty_seconds_at_25_hz_reaches_the_goal_without_overruns() {
    let s = setup();
    let mut robot = Faulty::new(&s, vec![]);
    let (rep, _, _) = run(&mut robot, 60.0, 1e9);
    assert_eq!(rep.overruns, 0, "{rep:?}");
    assert!(
        rep.ticks >= 1500 && rep.ticks <= 1500 + 25,
        "ticks {}",
        rep.ticks
    );
    assert_eq!(rep.stop_reason, "duration");
    assert!(rep.final_ee_error_m.unwrap() < 0.01, "{rep:?}");
    assert!(rep.min_clearance_m > 0.0, "{rep:?}");
    assert_eq!(rep.rejected_inputs, 0);
    // Command times are exactly the 40 ms grid.
    for w in robot.writes.windows(2) {
        assert_eq!(w[1].0.saturating_since(w[0].0), Duration::from_millis(40));
    }
}

/// From the last normal command on, every drive's command shrinks to zero by at most its
/// acceleration limit per tick, in the drive's own frame: the base's x and y in its body
/// frame at the yaw of each write (where the Dingo driver ramps; in the world frame a
/// turning chassis rotates the command), the arm per joint. `modes[k]` is the mode before
/// tick k.
fn assert_ramped_down(robot: &Faulty, modes: &[Mode]) {
    let s = setup();
    let a = s.model.acceleration_limit();
    let dt = 0.04;
    let first_stop = modes
        .iter()
        .position(|m| matches!(m, Mode::Stopping | Mode::Stopped))
        .expect("never stopped");
    let from = first_stop.saturating_sub(2);
    let after = &robot.writes[from..];
    assert!(after.len() >= 2, "no commands after the fault");
    let drive: Vec<(Time, [f64; 9])> = after
        .iter()
        .zip(&robot.write_yaws[from..])
        .map(|(&(t, mut v), &yaw)| {
            let body = world_to_body([v[0], v[1], v[2]], yaw);
            (v[0], v[1]) = (body.vx, body.vy);
            (t, v)
        })
        .collect();
    for w in drive.windows(2) {
        for i in 0..9 {
            let (v0, v1) = (w[0].1[i], w[1].1[i]);
            assert!(
                v1.abs() <= v0.abs() + 1e-12,
                "joint {i} sped up while stopping: {v0} -> {v1}"
            );
            assert!(
                (v1 - v0).abs() <= a[i] * dt + 1e-9,
                "joint {i} decelerated faster than its limit"
            );
        }
    }
    let last = after.last().unwrap().1;
    assert!(
        last.iter().all(|v| *v == 0.0),
        "did not reach zero: {last:?}"
    );
}

fn fault_case(fault: Fault, expect: &str) {
    let s = setup();
    // Inject while moving (0.6 s in, the arm and base are accelerating toward the goal).
    let t = 0.6;
    let mut robot = Faulty::new(&s, vec![(Time::from_secs_f64(t), fault)]);
    let (rep, ctrl, modes) = run(&mut robot, 20.0, 1e9);
    assert!(
        rep.stop_reason.contains(expect),
        "{fault:?}: stop reason {:?}",
        rep.stop_reason
    );
    assert!(ctrl.is_stopped());
    assert!(rep.ticks < 20 * 25, "stopped early");
    assert_ramped_down(&robot, &modes);
    // Detected within the HAL's status/state timeouts (0.2 s) plus a tick.
    let detected = modes.iter().position(|m| *m == Mode::Stopping).unwrap() as f64 * 0.04;
    assert!(
        detected <= t + 0.3,
        "{fault:?} detected only at {detected} s"
    );
}

#[test]
fn wheel_driver_fault_stops_the_robot() {
    fault_case(
        Fault::WheelFault {
            wheel: 1,
            bits: 0x01,
        },
        "hal",
    );
}

#[test]
fn silent_arm_stops_the_robot() {
    fault_case(Fault::ArmSilent, "hal");
}

#[test]
fn bus_off_stops_the_robot() {
    fault_case(Fault::BusOff, "hal");
}

#[test]
fn silent_wheel_driver_stops_the_robot() {
    fault_case(Fault::WheelSilent { wheel: 2 }, "hal");
}

#[test]
fn corrupt_frames_are_ignored_and_the_run_completes() {
    let s = setup();
    let junk = [
        CanFrame::new_extended(0x0202_1234, &[0xff; 8]).unwrap(),
        CanFrame::new_extended(0x1234, &[1, 2, 3]).unwrap(),
    ];
    let faults = (0..40)
        .map(|k| {
            (
                Time::from_secs_f64(0.5 + 0.05 * k as f64),
                Fault::Frame(junk[k % 2]),
            )
        })
        .collect();
    let mut robot = Faulty::new(&s, faults);
    let (rep, _, _) = run(&mut robot, 8.0, 1e9);
    assert_eq!(rep.stop_reason, "duration", "{rep:?}");
    assert!(rep.final_ee_error_m.unwrap() < 0.01);
}

#[test]
fn no_fresh_subgoal_means_hold() {
    let s = setup();
    let mut robot = Faulty::new(&s, vec![]);
    // Feed for 0.3 s (the robot is still accelerating), then nothing: within
    // subgoal_timeout the loop holds.
    let feed = 0.3;
    let (rep, ctrl, modes) = run(&mut robot, 6.0, feed);
    let timeout = s.loaded.config.rt.subgoal_timeout_s;
    let first_hold = modes
        .iter()
        .enumerate()
        .skip(5)
        .find(|(_, m)| **m == Mode::Holding)
        .map(|(k, _)| k as f64 * 0.04)
        .expect("never held");
    assert!(
        first_hold <= feed + timeout + 0.1,
        "held only at {first_hold} s"
    );
    assert_eq!(rep.stop_reason, "duration");
    // Holding damps the robot to rest.
    let last = robot.writes.iter().rev().nth(2).unwrap().1;
    assert!(
        last.iter().map(|v| v * v).sum::<f64>().sqrt() < 0.05,
        "still moving: {last:?}"
    );
    assert!(
        ctrl.ee_error().unwrap() > 0.01,
        "it should not have reached the goal"
    );
}

#[test]
fn bad_inputs_are_counted_and_never_reach_the_fabric() {
    let s = setup();
    let mut ctrl = s.controller();
    let now = Time::from_secs_f64(5.0);
    ctrl.handle(
        now,
        Input::Subgoal(Subgoal::at(1, now, 1.0, [f64::NAN, 0.0, 0.5])),
    );
    ctrl.handle(
        now,
        Input::Subgoal(Subgoal::at(2, now, 1.0, [1.0, 0.0, 9.0])),
    );
    ctrl.handle(
        now,
        Input::Subgoal(Subgoal::at(3, Time::from_secs_f64(1.0), 9.0, GOAL)),
    );
    assert_eq!(ctrl.stats.rejected_inputs, 3);
    assert!(ctrl.subgoal().is_none());
    ctrl.handle(now, Input::Subgoal(Subgoal::at(7, now, 1.0, GOAL)));
    ctrl.handle(
        now,
        Input::Subgoal(Subgoal::at(6, now, 1.0, [0.0, 0.0, 0.5])),
    );
    assert_eq!(ctrl.stats.rejected_inputs, 4);
    assert_eq!(ctrl.subgoal().unwrap().position, GOAL);
}
