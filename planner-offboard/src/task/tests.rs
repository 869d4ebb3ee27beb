//! The task's phases against a scripted world: the tool goes to each subgoal at once, the
//! hand closes on an object when one is there.

use super::*;
use crate::receding::GraspCandidate;
use nalgebra::{Matrix3, Vector3};

#[test]
fn a_blind_spell_stops_the_phase_clock() {
    let mut t = Task::new(cfg(), vec![job(0)], 0.0);
    let far = Observation {
        tool_position: Vector3::new(9.0, 9.0, 9.0),
        tool_rotation: Matrix3::identity(),
        gripper: None,
        waiting: false,
    };
    t.update(0.0, &far);
    // 30 s without a joint state, then seen again: still approaching, not timed out.
    t.blind(30.0);
    t.update(30.1, &far);
    assert_eq!(t.current(), Some((0, Phase::Approach)));
    assert_eq!(t.stats.retries, 0);
    // The negative case: the same 30 s observed (the robot simply not getting there).
    let mut t = Task::new(cfg(), vec![job(0)], 0.0);
    t.update(0.0, &far);
    t.update(30.1, &far);
    assert_eq!(t.stats.retries, 1, "the approach timed out");
}

pub(super) fn cfg() -> TaskConfig {
    TaskConfig {
        pregrasp_m: 0.1,
        lift_m: 0.1,
        reach_m: 0.02,
        reach_rad: 0.1,
        close_effort: 0.6,
        phase_timeout_s: 10.0,
        grasp_retries: 1,
    }
}

fn cand(x: f64, y: f64, z: f64) -> GraspCandidate {
    GraspCandidate {
        position: [x, y, z],
        orientation: [0.0, 0.0, 0.0, 1.0],
        approach: None,
    }
}

fn job(object: usize) -> Job {
    Job {
        object,
        grasp: cand(1.0, 0.0 + object as f64, 0.5),
        place: cand(-1.0, 0.0 + object as f64, 0.6),
    }
}

/// The tool pointing along +x (its z axis is world x).
fn tool_rot() -> Matrix3<f64> {
    Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0)
}

/// A scripted world: the planner's plan is the candidate itself (tool z along world x),
/// the tool is where the last subgoal was, the hand closes in 3 cycles on an object if
/// `object` and opens in 3.
struct World {
    t: f64,
    tool: Vector3<f64>,
    hand: GripperState,
    hand_timer: u32,
    object: bool,
    cycle: u32,
    /// A person walks near: the planner holds.
    waiting: bool,
    commands: Vec<GripperCommand>,
    phases: Vec<Phase>,
}

impl World {
    fn new(object: bool) -> Self {
        World {
            t: 0.0,
            tool: Vector3::new(0.0, 0.0, 0.8),
            hand: GripperState::default(),
            hand_timer: 0,
            object,
            cycle: 0,
            waiting: false,
            commands: Vec::new(),
            phases: Vec::new(),
        }
    }

    fn obs(&self) -> Observation {
        Observation {
            tool_position: self.tool,
            tool_rotation: tool_rot(),
            gripper: Some(self.hand),
            waiting: self.waiting,
        }
    }

    /// One 10 Hz cycle of the task (as the node runs it); `move_tool`: whether the fabric
    /// gets the tool to the subgoal.
    fn cycle(&mut self, task: &mut Task, move_tool: bool) {
        self.t += 0.1;
        self.cycle += 1;
        task.update(self.t, &self.obs());
        if let Some((_, p)) = task.current() {
            self.phases.push(p);
        }
        if let Some(c) = task.take_gripper_command() {
            self.commands.push(c);
            self.hand.target = c.position;
            self.hand.moving = true;
            self.hand_timer = 3;
        }
        let sent = match task.goal() {
            Goal::Plan { candidate, offset } => {
                let p = Vector3::from(candidate.position);
                Some(task.subgoal(offset, &p, &tool_rot()))
            }
            Goal::Straight(p, _) => Some(p),
            Goal::Hold | Goal::Finished => None,
        };
        if let (Some(s), true) = (sent, move_tool) {
            self.tool = s;
        }
        // The hand.
        if self.hand_timer > 0 {
            self.hand_timer -= 1;
            if self.hand_timer == 0 {
                self.hand.moving = false;
                let closing = self.hand.target > 0.5;
                self.hand.held = closing && self.object;
                self.hand.position = if !closing {
                    0.0
                } else if self.object {
                    0.5
                } else {
                    1.0
                };
            }
        }
    }
}

/// Cycles until the task is in `phase`, the fabric moving the tool except while the hand
/// closes (so a lift starts with the tool still at the grasp).
fn until(task: &mut Task, w: &mut World, phase: Phase) {
    while task.current().map(|c| c.1) != Some(phase) {
        let moving = task.current().map(|c| c.1) != Some(Phase::Close);
        w.cycle(task, moving);
        assert!(w.cycle < 600, "never reached {phase:?}");
    }
}

fn run(task: &mut Task, w: &mut World, cycles: u32) {
    for _ in 0..cycles {
        w.cycle(task, true);
        if task.current().is_none() {
            break;
        }
    }
}

#[test]
fn two_objects_go_through_every_phase_in_order() {
    let mut task = Task::new(cfg(), vec![job(0), job(1)], 0.0);
    let mut w = World::new(true);
    run(&mut task, &mut w, 400);
    assert_eq!(task.stats.placed, 2, "{:?}", task.outcomes());
    let seen: Vec<Phase> = w.phases.iter().fold(Vec::new(), |mut v, p| {
        if v.last() != Some(p) {
            v.push(*p);
        }
        v
    });
    use Phase::*;
    let one = [Approach, Grasp, Close, Lift, Carry, Place, Open, Retreat];
    assert_eq!(seen, [&one[..], &one[..], &[Home]].concat());
    // Home: where the tool was at the first observation.
    assert!(task.stats.home_reached);
    assert!(
        (w.tool - Vector3::new(0.0, 0.0, 0.8)).norm() < 1e-12,
        "{}",
        w.tool
    );
    // The hand: open at start, close, open; then the next job: close, open.
    let pos: Vec<f64> = w.commands.iter().map(|c| c.position).collect();
    assert_eq!(pos, [0.0, 1.0, 0.0, 1.0, 0.0]);
    assert_eq!(w.commands[1].max_effort, 0.6);
    assert_eq!(task.goal(), Goal::Finished);
    assert!(task.outcomes().iter().all(|o| o.1 == JobOutcome::Placed));
}

#[test]
fn pregrasp_and_preplace_stand_back_along_the_tool_axis_and_lift_carry_retreat_are_raised() {
    let mut task = Task::new(cfg(), vec![job(0)], 0.0);
    // Approach: the plan's tool pose backed off 0.1 m along −z_tool = −x.
    let Goal::Plan { candidate, offset } = task.goal() else {
        panic!("approach plans");
    };
    assert_eq!(offset, Offset::Back(0.1));
    let s = task.subgoal(offset, &Vector3::from(candidate.position), &tool_rot());
    assert!((s - Vector3::new(0.9, 0.0, 0.5)).norm() < 1e-12, "{s}");
    // Lift sends, unplanned, the grasp subgoal raised 0.1 m, and is judged reached against
    // it; carry and retreat plan 0.1 m above the place, sent backed off 0.1 m (the
    // preplace: the hand comes to the place along its approach axis, never over what
    // stands beside it, and leaves it the same way, up and back).
    let mut w = World::new(true);
    let mut seen = std::collections::BTreeMap::new();
    let mut lift = Vec::new();
    for _ in 0..200 {
        w.cycle(&mut task, true);
        match (task.current(), task.goal()) {
            (Some((_, phase)), Goal::Plan { candidate, offset }) => {
                seen.entry(format!("{phase:?}"))
                    .or_insert((candidate.position, offset));
            }
            (Some((_, Phase::Lift)), Goal::Straight(p, r)) => lift.push((p, r)),
            (_, Goal::Straight(..)) => panic!("only the lift is sent unplanned"),
            _ => {}
        }
    }
    assert!(!seen.contains_key("Lift"), "the lift is not planned");
    // The grasp subgoal is the plan's tool pose at (1, 0, 0.5): the lift is 0.1 m above
    // it, in its rotation, the same every cycle (one cycle: the tool gets there at once).
    assert_eq!(lift.len(), 1, "{lift:?}");
    assert!(
        (lift[0].0 - Vector3::new(1.0, 0.0, 0.6)).norm() < 1e-12,
        "{lift:?}"
    );
    assert_eq!(lift[0].1, tool_rot());
    let back = Offset::Back(0.1);
    assert_eq!(seen["Carry"], ([-1.0, 0.0, 0.7], back));
    assert_eq!(seen["Place"], ([-1.0, 0.0, 0.6], Offset::None));
    assert_eq!(seen["Retreat"], ([-1.0, 0.0, 0.7], back));
}

#[test]
fn closing_on_nothing_is_retried_then_fails_the_job_and_the_next_starts() {
    let mut task = Task::new(cfg(), vec![job(0), job(1)], 0.0);
    let mut w = World::new(false);
    // Job 0: nothing between the fingers, twice (one retry).
    while task.current().is_some_and(|(j, _)| j == 0) {
        w.cycle(&mut task, true);
        assert!(w.cycle < 300);
    }
    assert_eq!(task.outcomes()[0].1, JobOutcome::GraspFailed);
    assert_eq!(task.stats.retries, 1);
    // Two closes, each followed by an open.
    let closes = w.commands.iter().filter(|c| c.position == 1.0).count();
    assert_eq!(closes, 2);
    // Job 1 has its object.
    w.object = true;
    run(&mut task, &mut w, 400);
    assert_eq!(task.stats.placed, 1);
    assert_eq!(task.stats.grasp_failures, 1);
}

#[test]
fn a_drop_while_carrying_fails_the_job_without_a_retry() {
    let mut task = Task::new(cfg(), vec![job(0)], 0.0);
    let mut w = World::new(true);
    // Run until carrying, then drop.
    until(&mut task, &mut w, Phase::Carry);
    // It falls out at once (before the next cycle sees the tool above the place).
    w.object = false;
    w.hand.held = false;
    run(&mut task, &mut w, 50);
    assert_eq!(task.outcomes()[0].1, JobOutcome::Dropped(Phase::Carry));
    assert_eq!(task.stats.retries, 0);
    assert!(task.stats.stopped_dropped);
    assert_eq!(task.goal(), Goal::Finished, "no next job on its own");
    assert_eq!(
        w.commands.last().unwrap().position,
        1.0,
        "the hand was opened"
    );
    // A hand not heard from while carrying is not a drop.
    let mut task = Task::new(cfg(), vec![job(0)], 0.0);
    let mut w = World::new(true);
    until(&mut task, &mut w, Phase::Carry);
    let mut obs = w.obs();
    obs.gripper = None;
    task.update(w.t + 0.1, &obs);
    assert!(task.outcomes().is_empty(), "{:?}", task.outcomes());
}

#[test]
fn a_phase_that_never_arrives_times_out() {
    let mut task = Task::new(cfg(), vec![job(0)], 0.0);
    let mut w = World::new(true);
    until(&mut task, &mut w, Phase::Close);
    // The hand closes and holds; the fabric never gets the tool up.
    for _ in 0..120 {
        w.cycle(&mut task, false);
    }
    assert_eq!(task.outcomes()[0].1, JobOutcome::Timeout(Phase::Lift));
    // Holding: the task stops there, the hand is not opened.
    assert!(task.stats.stopped_holding);
    assert_eq!(task.goal(), Goal::Finished);
    assert_eq!(
        w.commands.last().unwrap().position,
        1.0,
        "the hand was opened"
    );
    // Negative case: a grasp phase that times out is retried first.
    let mut task = Task::new(cfg(), vec![job(0)], 0.0);
    let mut w = World::new(true);
    for _ in 0..120 {
        w.cycle(&mut task, false);
    }
    assert_eq!(task.stats.retries, 1);
    assert!(task.outcomes().is_empty());
    for _ in 0..120 {
        w.cycle(&mut task, false);
    }
    assert_eq!(task.outcomes()[0].1, JobOutcome::Timeout(Phase::Approach));
}

#[test]
fn every_bad_value_is_named() {
    let bad = TaskConfig {
        pregrasp_m: 0.0,
        lift_m: f64::NAN,
        reach_m: 1.0,
        reach_rad: -0.1,
        close_effort: 2.0,
        phase_timeout_s: 0.0,
        grasp_retries: 9,
    };
    let r = rgf_hal::config::validated("planner.toml", |e| bad.check(e));
    let errs: Vec<String> = r.unwrap_err().iter().map(|e| e.to_string()).collect();
    for f in [
        "task.pregrasp_m",
        "task.lift_m",
        "task.reach_m",
        "task.reach_rad",
        "task.close_effort",
        "task.phase_timeout_s",
        "task.grasp_retries",
    ] {
        assert!(errs.iter().any(|e| e.contains(f)), "{f}: {errs:?}");
    }
    assert!(rgf_hal::config::validated("planner.toml", |e| cfg().check(e)).is_ok());
}

#[test]
fn waiting_for_a_moving_obstacle_does_not_count_against_the_phase() {
    let mut task = Task::new(cfg(), vec![job(0)], 0.0);
    let mut w = World::new(true);
    // Held, lifting: 15 s (past the 10 s timeout) waiting for a person, the tool still.
    until(&mut task, &mut w, Phase::Lift);
    w.waiting = true;
    for _ in 0..150 {
        w.cycle(&mut task, false);
    }
    assert!(task.outcomes().is_empty(), "{:?}", task.outcomes());
    // Then it goes on and places.
    w.waiting = false;
    run(&mut task, &mut w, 300);
    assert_eq!(task.stats.placed, 1, "{:?}", task.outcomes());
    // Waiting pauses the clock for at most another phase_timeout_s: 25 s waiting times out.
    let mut task = Task::new(cfg(), vec![job(0)], 0.0);
    let mut w = World::new(true);
    until(&mut task, &mut w, Phase::Lift);
    w.waiting = true;
    for _ in 0..250 {
        w.cycle(&mut task, false);
    }
    assert_eq!(task.outcomes()[0].1, JobOutcome::Timeout(Phase::Lift));
    // Negative case: 15 s not waiting times the lift out.
    let mut task = Task::new(cfg(), vec![job(0)], 0.0);
    let mut w = World::new(true);
    until(&mut task, &mut w, Phase::Lift);
    for _ in 0..150 {
        w.cycle(&mut task, false);
    }
    assert_eq!(task.outcomes()[0].1, JobOutcome::Timeout(Phase::Lift));
}

#[test]
fn a_subgoal_is_reached_only_with_both_axes_aligned() {
    let mut task = Task::new(cfg(), vec![job(0)], 0.0);
    let r = tool_rot();
    let p = Vector3::new(1.0, 0.0, 0.5);
    task.subgoal(Offset::None, &p, &r);
    let at = |rot: Matrix3<f64>| Observation {
        tool_position: p,
        tool_rotation: rot,
        gripper: None,
        waiting: false,
    };
    // Independently: rotations about the tool's z (turns x only) and x (turns z only).
    let about = |axis: Vector3<f64>, a: f64| {
        r * *nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), a).matrix()
    };
    assert!(task.reached(&at(r)));
    assert!(task.reached(&at(about(Vector3::z(), 0.09))));
    assert!(
        !task.reached(&at(about(Vector3::z(), 0.11))),
        "x axis 0.11 rad off"
    );
    assert!(
        !task.reached(&at(about(Vector3::x(), 0.11))),
        "z axis 0.11 rad off"
    );
    let mut off = at(r);
    off.tool_position += Vector3::new(0.0, 0.021, 0.0);
    assert!(!task.reached(&off), "2.1 cm off");
}

#[test]
fn the_hand_may_touch_what_it_works_on_and_what_it_just_left_but_not_going_home() {
    let mut task = Task::new(cfg(), vec![job(0), job(1)], 0.0);
    let mut w = World::new(true);
    // Far from everything (the tool 0.8 m up, 1.1 m from the grasp): nowhere.
    w.cycle(&mut task, false);
    assert_eq!(task.current(), Some((0, Phase::Approach)));
    assert_eq!(task.touch(), None);
    until(&mut task, &mut w, Phase::Grasp);
    assert_eq!(task.touch(), Some(job(0).grasp.position));
    until(&mut task, &mut w, Phase::Lift);
    assert_eq!(task.touch(), None, "carrying: the object is in the hand");
    until(&mut task, &mut w, Phase::Retreat);
    assert_eq!(task.touch(), Some(job(0).place.position));
    // The next job's approach, the tool where the retreat left it, 0.14 m from the object
    // it set down (0.1 m back, 0.1 m up): it may still touch that one ...
    until(&mut task, &mut w, Phase::Approach);
    assert_eq!(task.current(), Some((1, Phase::Approach)));
    let at = |p: Vector3<f64>| Observation {
        tool_position: p,
        ..w.obs()
    };
    let left = Vector3::from(job(0).place.position);
    task.update(w.t + 0.05, &at(left + Vector3::new(-0.1, 0.0, 0.1)));
    assert_eq!(task.current(), Some((1, Phase::Approach)));
    assert_eq!(task.touch(), Some(job(0).place.position));
    // ... half-way (far from both): nowhere; 0.15 m before the next grasp (not yet at its
    // pregrasp): only the next object.
    let next = Vector3::from(job(1).grasp.position);
    task.update(w.t + 0.1, &at(Vector3::new(0.0, 0.5, 0.55)));
    assert_eq!(task.current(), Some((1, Phase::Approach)));
    assert_eq!(task.touch(), None);
    task.update(w.t + 0.2, &at(next - Vector3::new(0.15, 0.0, 0.0)));
    assert_eq!(task.current(), Some((1, Phase::Approach)));
    assert_eq!(task.touch(), Some(job(1).grasp.position));
    // Going home beside the last object it set down (as near as the approach above):
    // nowhere.
    until(&mut task, &mut w, Phase::Home);
    assert_eq!(task.stats.placed, 2);
    let last = Vector3::from(job(1).place.position);
    let beside = Observation {
        tool_position: last + Vector3::new(-0.1, 0.0, 0.1),
        ..w.obs()
    };
    task.update(w.t + 0.1, &beside);
    assert_eq!(task.current(), Some((2, Phase::Home)));
    assert_eq!(task.touch(), None);
}
