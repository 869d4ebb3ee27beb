//! Pick and place with the deployed processes over real DDS (loopback, its own domain):
//! `rgf-planner node` runs the task (`task` in; `gripper_command`, `task_state` out) and
//! `rgf-controller --hal dingo-kinova` drives the real Kortex arm and gripper drivers and the
//! `cmd_vel` base against this test's fake ros2_kortex (arm, and the Gen3 Lite's
//! `GripperCommand` action server: the finger stops on an object and the goal ends stalled,
//! as ros2_kortex's GripperActionController with `allow_stalling` does) and Clearpath base
//! (`rgf_system_tests::fake_kortex`, `::fake_gripper`).
//!
//! One task of two jobs, sent as `rgf_msgs/PickPlaceTask`:
//!
//! - job 0 has an object between the fingers when they close: the task goes through every
//!   phase, approach to retreat, and places it. Checked independently of the planner's own
//!   judgement: when the hand opens the tool (forward kinematics of the fake's own joint and
//!   base state) is within 3 cm of the place;
//! - job 1 has none: the hand closes fully, the grasp is retried once, then the job fails
//!   (`grasp_failures` 1) — the negative case of held;
//! - then the tool goes home and `task_state` reports the task ended, with every count;
//! - a second task sent while the first runs is refused as busy (counted by the node).

use nalgebra::{Matrix3, Rotation3, SVector, UnitQuaternion, Vector3};
use rgf_controller::app::Setup;
use rgf_controller::kinematics::{self, Data};
use rgf_ros::msgs::builtin;
use rgf_ros::msgs::geometry_msgs::{Point, Pose, Quaternion};
use rgf_ros::msgs::rgf::{GraspCandidate, PickPlaceJob, PickPlaceTask, TaskState};
use rgf_ros::msgs::std_msgs::Header;
use rgf_ros::node::{qos, RosNode};
use rgf_system_tests::fake_gripper::FakeGripperController;
use rgf_system_tests::fake_kortex::{cmd_vel_deploy, FakeKortex};
use rgf_system_tests::{deployed_bin, last_json, Running};
use std::time::{Duration, Instant};

const DOMAIN: u16 = 69;
/// Where the fingers stop on the object (rad of the finger joint; 0.81 is closed).
const OBJECT_RAD: f64 = 0.4;
const GRASP: [f64; 3] = [0.95, 0.25, 0.55];
const PLACE: [f64; 3] = [0.95, -0.25, 0.55];
const EMPTY: [f64; 3] = [0.95, 0.0, 0.55];

/// A grasp of an upright object from the side: the tool approaches along world x (the
/// candidate's z), turning freely about the vertical (its x).
fn candidate(object: &str, at: [f64; 3]) -> GraspCandidate {
    let r = Matrix3::from_columns(&[Vector3::z(), -Vector3::y(), Vector3::x()]);
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    GraspCandidate {
        header: Header::new(builtin::Time::now(), "world"),
        object: object.into(),
        pose: Pose {
            position: Point {
                x: at[0],
                y: at[1],
                z: at[2],
            },
            orientation: Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            },
        },
        free_axis: GraspCandidate::AXIS_X,
        approach_axis: GraspCandidate::AXIS_Z,
        angle_min: 0.0,
        angle_max: 0.6,
    }
}

fn task(seq: u64) -> PickPlaceTask {
    PickPlaceTask {
        header: Header::new(builtin::Time::now(), "world"),
        seq,
        jobs: vec![
            PickPlaceJob {
                grasp: candidate("cube", GRASP),
                place: candidate("cube", PLACE),
            },
            PickPlaceJob {
                grasp: candidate("nothing", EMPTY),
                place: candidate("nothing", PLACE),
            },
        ],
    }
}

#[test]
fn the_planner_node_picks_places_and_fails_an_empty_grasp_over_dds() {
    // Built first: nothing below may wait on cargo with the fake's topics silent.
    deployed_bin("rgf-controller", "rgf-controller");
    deployed_bin("rgf-planner", "rgf-planner");
    let scratch = cmd_vel_deploy("ros-task");
    let config = scratch.path("controller.toml");
    let setup = Setup::load(&config).expect("scratch config");
    let model = &setup.model;
    let mut data = Data::new(model);
    let mut tool_at = |q: [f64; 9]| {
        kinematics::forward(model, &mut data, &SVector::from(q), &SVector::zeros());
        *data.frame_position(model.ee_frame())
    };
    let mut grip = FakeGripperController::new(DOMAIN, &setup.hal, false);
    let mut peer = FakeKortex::new(DOMAIN, &setup);
    let mut node = RosNode::new("robot1", "rgf_test_operator", DOMAIN).expect("node");
    let tasks = node
        .publisher::<PickPlaceTask>("task", qos::reliable(4))
        .unwrap();
    let states = node
        .subscription::<TaskState>("task_state", qos::latched(1))
        .unwrap();
    let spin = |grip: &mut FakeGripperController, peer: &mut FakeKortex| {
        grip.step();
        peer.finger_rad = grip.finger_rad();
        peer.step();
        std::thread::sleep(Duration::from_millis(10));
    };
    // ros2_kortex is up before the controller, as on the robot.
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(500) {
        spin(&mut grip, &mut peer);
    }
    let c = config.to_str().unwrap();
    let ctl = Running::deployed(
        "rgf-controller",
        "rgf-controller",
        DOMAIN,
        &[
            "--config",
            c,
            "--hal",
            "dingo-kinova",
            "--json",
            "--ns",
            "robot1",
            "--duration",
            "200",
        ],
    );
    let p = scratch.path("planner.toml");
    let planner = Running::deployed(
        "rgf-planner",
        "rgf-planner",
        DOMAIN,
        &[
            "node",
            "--config",
            p.to_str().unwrap(),
            "--ns",
            "robot1",
            "--json",
            "--duration",
            "200",
        ],
    );
    let (mut ctl, mut planner) = (ctl, planner);
    grip.set_object(Some(OBJECT_RAD));

    // Until the task has ended: the task is resent until the node reports it (a resend is
    // ignored); phases are recorded as task_state reports them.
    let mut phases: Vec<(u32, String)> = Vec::new();
    let mut last: Option<TaskState> = None;
    let mut tool_at_open = None;
    let mut busy_sent = false;
    let t0 = Instant::now();
    let mut last_send = Instant::now() - Duration::from_secs(1);
    while t0.elapsed() < Duration::from_secs(150) {
        spin(&mut grip, &mut peer);
        for (name, proc_) in [("controller", &mut ctl), ("planner", &mut planner)] {
            if let Some(st) = proc_.exited() {
                panic!("the {name} exited early ({st}); phases {phases:?}");
            }
        }
        let taken = last.as_ref().is_some_and(|s| s.task_seq == 5);
        if !taken && last_send.elapsed() > Duration::from_millis(500) {
            tasks.publish(task(5)).expect("publish task");
            last_send = Instant::now();
        }
        while let Ok(Some((s, _))) = states.take() {
            if phases.last() != Some(&(s.job, s.phase.clone())) {
                eprintln!(
                    "{:6.1} s: job {} {} (held {})",
                    t0.elapsed().as_secs_f64(),
                    s.job,
                    s.phase,
                    s.held
                );
                phases.push((s.job, s.phase.clone()));
                if (s.job, s.phase.as_str()) == (0, "open") {
                    tool_at_open = Some(tool_at(peer.q9()));
                }
                if (s.job, s.phase.as_str()) == (1, "approach") {
                    // Nothing between the fingers for the second job.
                    grip.set_object(None);
                }
            }
            last = Some(s);
        }
        if taken && !busy_sent {
            tasks.publish(task(6)).expect("publish task");
            busy_sent = true;
        }
        if last
            .as_ref()
            .is_some_and(|s| s.task_seq == 5 && s.phase.is_empty())
        {
            break;
        }
    }
    let out = planner.terminate(Duration::from_secs(5));
    let report = last_json(&out);
    let ctl_report = last_json(&ctl.terminate(Duration::from_secs(10)));
    let s = last.expect("no task_state heard");
    eprintln!("task_state at the end: {s:?}");
    eprintln!("fake gripper: {:?}", grip.counters());
    eprintln!("planner task report: {}", report["task"]);

    assert!(
        s.phase.is_empty(),
        "the task did not end within 150 s: {phases:?}"
    );
    let job0: Vec<&str> = phases
        .iter()
        .filter(|(j, _)| *j == 0)
        .map(|(_, p)| p.as_str())
        .collect();
    let every = [
        "approach", "grasp", "close", "lift", "carry", "place", "open", "retreat",
    ];
    assert_eq!(job0, every, "job 0's phases");
    let at = tool_at_open.expect("job 0 opened");
    let off = (at - Vector3::from(PLACE)).norm();
    assert!(off <= 0.03, "the hand opened {off:.3} m from the place");
    assert_eq!((s.placed, s.grasp_failures, s.retries), (1, 1, 1), "{s:?}");
    assert_eq!((s.drops, s.timeouts, s.jobs), (0, 0, 2), "{s:?}");
    assert!(phases.iter().any(|(_, p)| p == "home"), "{phases:?}");
    let g = grip.counters();
    assert!(
        g.stalled >= 1,
        "the close on the object ends stalled: {g:?}"
    );
    assert!(
        g.reached >= 2,
        "the empty closes and the opens reach their goal: {g:?}"
    );
    // The phases were planned, not reached by recovery alone (a candidate the NLP refused
    // used to be accepted and left to the relaxed fabric).
    let (cycles, failures) = (
        report["cycles"].as_u64().unwrap(),
        report["failures"].as_u64().unwrap(),
    );
    assert!(
        failures * 4 <= cycles,
        "{failures} of {cycles} planner cycles failed"
    );
    let t = &report["task"];
    assert_eq!(t["tasks_taken"], 1, "{t}");
    assert_eq!(t["tasks_refused"], 1, "the task sent while one ran: {t}");
    assert!(
        t["last_refusal"]
            .as_str()
            .unwrap_or("")
            .contains("task 5 is running"),
        "{t}"
    );
    assert!(t["gripper_commands"].as_u64().unwrap() >= 5, "{t}");
    assert_eq!(t["publish_errors"], 0, "{t}");
    // Every gripper command the node sent reached the controller's loop.
    let c = &ctl_report["ros"]["counters"];
    assert_eq!(c["gripper_commands_accepted"], t["gripper_commands"], "{c}");
    assert_eq!(peer.publish_errors, 0);
}
