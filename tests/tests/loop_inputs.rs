//! The loop's input path and command limits, through the shipped loop body
//! (`rt::loop_body`) over the mock HAL with the deployed drivers' settings:
//!
//! * Every command stays inside the drivers' limits in the frame each checks: an
//!   out-of-reach goal straight up (`0, 0, 1.2`; the highest tool point is about 1.09 m) runs
//!   to its duration with no HAL fault and ends at the nearest reachable point. Negative
//!   case: the same run limited only by the URDF (1.6–3.2 rad/s) is stopped by the Kinova
//!   driver (`hal: out of range`, 0.5 rad/s in hal.toml).
//! * Perception that goes quiet is dropped every tick, not when the next message comes,
//!   and with `[input] obstacles_required` the robot holds until it is fresh again.

use rgf_controller::fabrics::{Obstacle, Shape};
use rgf_controller::rt::{
    loop_body, CommandLimits, Controller, Input, Mode, ObstacleSet, Source, Subgoal,
};
use rgf_hal::mock::MockRobot;
use rgf_hal::{Clock, Lifecycle, SimClock};
use rgf_system_tests::setup;
use std::time::Duration;

struct Run {
    ctrl: Controller,
    hal_fault: Option<String>,
    modes: Vec<Mode>,
}

/// Runs `secs` of 25 Hz ticks toward `goal`, perception (`world`) sent while
/// `perceive(t)` holds.
fn drive(
    mut ctrl: Controller,
    goal: [f64; 3],
    secs: f64,
    world: &[Obstacle],
    perceive: impl Fn(f64) -> bool,
) -> Run {
    let s = setup();
    let mut hw = MockRobot::from_config(&s.hal);
    let mut clock = SimClock::default();
    hw.configure(&mut clock).unwrap();
    hw.activate(&mut clock).unwrap();
    let mut gripper = rgf_system_tests::active_gripper(&s, &mut clock);
    let t0 = clock.now();
    let mut modes = Vec::new();
    let mut hal_fault = None;
    for k in 0..(secs * 25.0) as u64 {
        let t = k as f64 * 0.04;
        let now = t0 + Duration::from_millis(40 * k);
        let mut inputs = vec![Input::Subgoal(Subgoal::at(k + 1, now, 0.5, goal))];
        if perceive(t) {
            inputs.push(Input::Obstacles(ObstacleSet {
                source: Source::Perception,
                stamp: now,
                obstacles: world.iter().copied().collect(),
            }));
        }
        let mut it = inputs.into_iter();
        loop_body(&mut ctrl, &mut hw, &mut gripper, now, &mut || it.next());
        modes.push(ctrl.mode());
        if ctrl.stop_reason().is_some() {
            hal_fault = ctrl.stop_reason().map(|r| r.to_string());
            break;
        }
    }
    Run {
        ctrl,
        hal_fault,
        modes,
    }
}

#[test]
fn out_of_reach_goal_runs_inside_the_drivers_limits_and_ends_at_the_nearest_point() {
    let s = setup();
    let r = drive(s.controller(), [0.0, 0.0, 1.2], 12.0, &[], |_| true);
    assert_eq!(r.hal_fault, None, "the drivers refused a command");
    assert!(r.ctrl.stats.limited_ticks > 0, "the limits never bound");
    let ee = r.ctrl.ee_position();
    assert!(ee.z > 0.95, "did not reach up: tool at {ee:?}");
    // At rest at the end (the nearest reachable point, not still climbing).
    assert!(r.ctrl.command().norm() < 0.05, "{:?}", r.ctrl.command());

    // Negative case: the URDF's limits alone produce commands the Kinova driver refuses.
    let urdf_only = s
        .controller()
        .with_command_limits(CommandLimits::of_model(&s.model));
    let r = drive(urdf_only, [0.0, 0.0, 1.2], 12.0, &[], |_| true);
    let why = r.hal_fault.expect("the URDF-limited run was not stopped");
    assert!(why.contains("out of range"), "{why}");
}

#[test]
fn stale_perception_is_dropped_every_tick_and_the_robot_holds() {
    let s = setup();
    let sphere = Obstacle::fixed(Shape::Sphere {
        center: nalgebra::Vector3::new(3.0, 3.0, 0.5),
        radius: 0.2,
    });
    // Perception for the first 2 s only.
    let r = drive(s.controller(), [1.0, 0.4, 0.6], 4.0, &[sphere], |t| t < 2.0);
    assert_eq!(r.hal_fault, None);
    let st = &r.ctrl.stats;
    assert_eq!(st.stale_sources, 1, "perception expired once");
    assert!(
        r.ctrl.obstacles().is_empty(),
        "the stale sphere is still avoided"
    );
    // Running while perception is fresh; holding from max_age_s (0.5 s) after it stopped.
    assert_eq!(r.modes[40], Mode::Running);
    let held = r.modes.iter().skip(((2.0 + 0.5 + 0.08) * 25.0) as usize);
    assert!(held.clone().all(|m| *m == Mode::Holding), "did not hold");
    assert!(
        st.perception_stale_ticks >= 30,
        "{}",
        st.perception_stale_ticks
    );

    // With obstacles_required = false the same run keeps going.
    let mut loaded = s.loaded.config.clone();
    loaded.input.obstacles_required = false;
    let ctrl = Controller::new(
        s.model.clone(),
        rgf_controller::fabrics::Fabric::new(loaded.fabrics).unwrap(),
        loaded.rt,
        loaded.input,
    )
    .with_command_limits(s.command_limits());
    let r = drive(ctrl, [1.0, 0.4, 0.6], 4.0, &[sphere], |t| t < 2.0);
    assert_eq!(r.ctrl.stats.perception_stale_ticks, 0);
    assert_eq!(*r.modes.last().unwrap(), Mode::Running);
}
