//! Zero heap allocations per tick of the real-time loop (controller + mock HAL + the
//! gripper closing and opening on an object + input queue), proven with a counting global allocator. This file is its own test binary with a
//! single test, so no other thread allocates meanwhile.

use heapless::spsc::Queue;
use rgf_controller::fabrics::{Obstacle, Shape};
use rgf_controller::rt::{
    run_loop, Controller, GripperRequest, Input, ObstacleSet, RunOptions, Source, Subgoal,
    Telemetry,
};
use rgf_hal::alloc_count::{count, CountingAlloc};
use rgf_hal::mock::MockRobot;
use rgf_hal::GripperCommand;
use rgf_hal::{Clock, Lifecycle, SimClock, Time};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

#[test]
fn loop_ticks_do_not_allocate() {
    let s = rgf_system_tests::setup();
    let mut ctrl = s.controller();
    let mut robot = MockRobot::from_config(&s.hal);
    let mut clock = SimClock::default();
    robot.configure(&mut clock).unwrap();
    robot.activate(&mut clock).unwrap();
    let mut gripper = rgf_system_tests::active_gripper(&s, &mut clock);
    gripper.set_object(Some(0.04));
    let mut q: Queue<Input, 16> = Queue::new();
    let (mut tx, mut rx) = q.split();
    let mut tq: Queue<Telemetry, 64> = Queue::new();
    let (mut ttx, mut trx) = tq.split();
    let stop = AtomicBool::new(false);
    let start = clock.now();
    let mut obstacles = heapless::Vec::new();
    for k in 0..8 {
        let _ = obstacles.push(Obstacle::fixed(Shape::Sphere {
            center: [0.3 + 0.2 * k as f64, -0.8, 0.5].into(),
            radius: 0.1,
        }));
    }
    let mut tick = 0u64;
    let mut held_ticks = 0u64;
    let (mut at_10, mut at_end) = (0, 0);
    let mut hook = |now: Time, _c: &mut Controller| {
        tick += 1;
        // Inputs and telemetry flow every tick, as in the real process.
        let _ = tx.enqueue(Input::Subgoal(Subgoal::at(tick, now, 0.5, [1.0, 0.4, 0.6])));
        if tick.is_multiple_of(5) {
            let _ = tx.enqueue(Input::Obstacles(ObstacleSet {
                source: Source::Perception,
                stamp: now,
                obstacles: obstacles.clone(),
            }));
        }
        // The hand closes on its object and opens again, every 3 s.
        if tick.is_multiple_of(75) {
            let _ = tx.enqueue(Input::Gripper(GripperRequest {
                seq: tick,
                stamp: now,
                command: GripperCommand {
                    position: if tick.is_multiple_of(150) { 1.0 } else { 0.0 },
                    max_effort: 0.5,
                },
            }));
        }
        while let Some(t) = trx.dequeue() {
            held_ticks += u64::from(t.gripper.is_some_and(|g| g.held));
        }
        if tick == 10 {
            at_10 = count();
        }
        if tick == 750 {
            at_end = count();
        }
    };
    let opts = RunOptions {
        until: Some(start + Duration::from_secs(30)),
        stop: &stop,
        sim_time: true,
    };
    let rep = run_loop(
        &mut ctrl,
        &mut robot,
        &mut gripper,
        &mut clock,
        &mut rx,
        Some(&mut ttx),
        &mut hook,
        &opts,
    );
    assert_eq!(rep.stop_reason, "duration");
    assert!(
        held_ticks > 100,
        "the hand held its object ({held_ticks} ticks)"
    );
    assert!(rep.gripper.commanded >= 9, "{:?}", rep.gripper);
    assert!(at_end > 0, "the run was shorter than 750 ticks");
    assert_eq!(
        at_end - at_10,
        0,
        "{} allocations in 740 ticks",
        at_end - at_10
    );
}
