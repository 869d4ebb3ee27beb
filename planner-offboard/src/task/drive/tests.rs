//! The task driver against messages and a scripted hand: message checks, one task at a
//! time, the holding refusal, gripper numbering and resends.

use super::*;
use rgf_ros::msgs::geometry_msgs::Pose;
use rgf_ros::msgs::rgf::{GraspCandidate as CandidateMsg, PickPlaceJob};

fn candidate(object: &str, x: f64) -> CandidateMsg {
    let mut pose = Pose::default();
    pose.position.x = x;
    pose.orientation.w = 1.0;
    CandidateMsg {
        header: Header::new(builtin::Time::from_nanos(0), "world"),
        object: object.into(),
        pose,
        free_axis: CandidateMsg::AXIS_X,
        approach_axis: CandidateMsg::AXIS_Z,
        angle_min: 0.0,
        angle_max: 0.5,
    }
}

fn task(n: usize) -> PickPlaceTask {
    PickPlaceTask {
        header: Header::new(builtin::Time::from_nanos(0), "world"),
        seq: 7,
        jobs: (0..n)
            .map(|k| PickPlaceJob {
                grasp: candidate(&format!("cube{k}"), k as f64),
                place: candidate(&format!("cube{k}"), -(k as f64)),
            })
            .collect(),
    }
}

#[test]
fn a_task_message_becomes_its_jobs_in_order() {
    let (jobs, names) = jobs_from_msg(&task(3)).unwrap();
    assert_eq!(names, ["cube0", "cube1", "cube2"]);
    assert_eq!(jobs.len(), 3);
    assert_eq!(jobs[2].object, 2);
    assert_eq!(jobs[2].grasp.position, [2.0, 0.0, 0.0]);
    assert_eq!(jobs[2].place.position, [-2.0, 0.0, 0.0]);
    assert_eq!(jobs[1].grasp.approach.unwrap().angle, [0.0, 0.5]);
}

#[test]
fn a_bad_task_is_refused_whole_naming_the_job() {
    assert_eq!(
        jobs_from_msg(&task(0)),
        Err(TaskInputError::Empty { seq: 7 })
    );
    assert!(matches!(
        jobs_from_msg(&task(MAX_JOBS + 1)),
        Err(TaskInputError::TooMany { n: 17, .. })
    ));
    let mut m = task(3);
    m.jobs[1].place.pose.orientation.w = f64::NAN;
    let e = jobs_from_msg(&m).unwrap_err();
    assert!(
        matches!(
            e,
            TaskInputError::Job {
                job: 1,
                which: "place",
                ..
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string()
            .starts_with("task 7: job 1 place: grasp candidate"),
        "{e}"
    );
    // An interval the NLP refuses (its angle is unsigned, from the approach axis) is
    // refused here, not accepted and then failed at every planner cycle.
    let mut m = task(2);
    m.jobs[1].grasp.angle_min = -0.5;
    let e = jobs_from_msg(&m).unwrap_err();
    assert!(
        e.to_string().contains("0 <= angle_min <= angle_max <= pi"),
        "{e}"
    );
    let mut m = task(2);
    m.jobs[0].grasp.header.frame_id = "base_link".into();
    assert!(matches!(
        jobs_from_msg(&m),
        Err(TaskInputError::Job {
            job: 0,
            which: "grasp",
            ..
        })
    ));
}

#[test]
fn one_task_at_a_time_in_increasing_seq() {
    let cfg = crate::task::tests::cfg();
    let mut cur = None;
    let mut m = task(1);
    assert_eq!(
        take_task(&mut cur, None, &m, 0.0, 50, None),
        Err(TaskInputError::NotConfigured { seq: 7 })
    );
    assert_eq!(take_task(&mut cur, Some(cfg), &m, 0.0, 50, None), Ok(true));
    let first = cur
        .as_mut()
        .unwrap()
        .gripper_command(builtin::Time::from_nanos(0), 0.0, None);
    assert_eq!(first.unwrap().seq, 51);
    // A resend is ignored; another task while this one runs is refused, naming it.
    assert_eq!(take_task(&mut cur, Some(cfg), &m, 1.0, 50, None), Ok(false));
    m.seq = 8;
    let busy = take_task(&mut cur, Some(cfg), &m, 1.0, 50, None).unwrap_err();
    assert!(
        matches!(
            busy,
            TaskInputError::Busy {
                running: 7,
                job: 0,
                ..
            }
        ),
        "{busy}"
    );
    assert_eq!(
        busy.to_string(),
        "task 8: task 7 is running (job 0, approach)"
    );
    // Its job times out (approach, then the retry): the task goes home, then ends.
    let far = Observation {
        tool_position: Vector3::new(9.0, 9.0, 9.0),
        tool_rotation: Matrix3::identity(),
        gripper: None,
        waiting: false,
    };
    let d = cur.as_mut().unwrap();
    for k in 1..=4 {
        d.begin(k as f64 * (cfg.phase_timeout_s + 1.0), &far);
    }
    assert!(!d.running(), "{:?}", d.task.current());
    m.seq = 6;
    assert_eq!(
        take_task(&mut cur, Some(cfg), &m, 100.0, 50, None),
        Err(TaskInputError::OutOfOrder { seq: 6, last: 7 })
    );
    m.seq = 9;
    assert_eq!(
        take_task(&mut cur, Some(cfg), &m, 100.0, 50, None),
        Ok(true)
    );
    let d = cur.as_mut().unwrap();
    assert_eq!(d.task_seq(), 9);
    // Gripper commands go on from the last task's (51 was its last taken), never back
    // to 51: the controller's bridge would refuse it as out of order.
    let next = d
        .gripper_command(builtin::Time::from_nanos(0), 100.0, None)
        .unwrap();
    assert_eq!(next.seq, 52);
}

/// The negative case of a new task: one that would open a hand holding an object.
#[test]
fn no_new_task_while_the_hand_holds_an_object() {
    let cfg = crate::task::tests::cfg();
    let held = GripperState {
        position: 0.4,
        target: 1.0,
        moving: false,
        held: true,
        stamp: Time::ZERO,
    };
    let mut cur = None;
    let mut m = task(1);
    // After a planner restart, with the hand heard holding: refused.
    assert_eq!(
        take_task(&mut cur, Some(cfg), &m, 0.0, 50, Some(true)),
        Err(TaskInputError::Holding { seq: 7 })
    );
    assert_eq!(
        take_task(&mut cur, Some(cfg), &m, 0.0, 50, Some(false)),
        Ok(true)
    );
    // The job grasps and lifts, then Lift times out: the task stops holding.
    let d = cur.as_mut().unwrap();
    let at = |p: [f64; 3], back: f64| Observation {
        tool_position: Vector3::from(p) - Vector3::z() * back,
        tool_rotation: Matrix3::identity(),
        gripper: Some(held),
        waiting: false,
    };
    d.begin(0.0, &at([0.0; 3], cfg.pregrasp_m));
    d.planned(&Vector3::zeros(), &Matrix3::identity());
    d.begin(0.1, &at([0.0; 3], cfg.pregrasp_m));
    d.planned(&Vector3::zeros(), &Matrix3::identity());
    d.begin(0.2, &at([0.0; 3], 0.0));
    // Held: the lift, unplanned, straight up from the grasp subgoal sent (the origin).
    let up = (Vector3::z() * cfg.lift_m, Matrix3::identity());
    assert_eq!(d.begin(0.3, &at([0.0; 3], 0.0)), Step::Hold(Some(up)));
    assert_eq!(d.task.current().map(|c| c.1), Some(Phase::Lift));
    d.begin(0.4 + cfg.phase_timeout_s + 1.0, &at([0.0; 3], 0.0));
    assert!(d.task.stats.stopped_holding && !d.running());
    // A new task is refused while the hand is heard holding or not heard at all …
    m.seq = 8;
    for hand in [Some(true), None] {
        assert_eq!(
            take_task(&mut cur, Some(cfg), &m, 30.0, 50, hand),
            Err(TaskInputError::Holding { seq: 8 }),
            "{hand:?}"
        );
    }
    // … and taken once the hand is heard open and empty.
    assert_eq!(
        take_task(&mut cur, Some(cfg), &m, 30.0, 50, Some(false)),
        Ok(true)
    );
}

#[test]
fn a_faulted_or_garbled_hand_is_not_heard() {
    let ok = GripperStateMsg {
        position: 0.4,
        target: 1.0,
        moving: false,
        held: true,
        ..Default::default()
    };
    let g = gripper_observed(&ok).unwrap();
    assert!(g.held && !g.moving && g.position == 0.4 && g.target == 1.0);
    for bad in [
        GripperStateMsg {
            fault: true,
            ..ok.clone()
        },
        GripperStateMsg {
            position: f64::NAN,
            ..ok.clone()
        },
        GripperStateMsg {
            target: 1.5,
            ..ok.clone()
        },
    ] {
        assert_eq!(gripper_observed(&bad), None, "{bad:?}");
    }
}

#[test]
fn the_driver_numbers_gripper_commands_and_reports_its_phase() {
    let cfg = crate::task::tests::cfg();
    let mut d = TaskDriver::new(cfg, jobs_from_msg(&task(2)).unwrap(), 7, 0.0, 1000);
    let obs = Observation {
        tool_position: Vector3::new(5.0, 5.0, 5.0),
        tool_rotation: Matrix3::identity(),
        gripper: None,
        waiting: false,
    };
    let Step::Plan(c) = d.begin(0.0, &obs) else {
        panic!("the first job plans");
    };
    assert_eq!(c.position, [0.0, 0.0, 0.0]);
    // The task opens the hand first: command 1001, then none until the next.
    let open = d
        .gripper_command(builtin::Time::from_nanos(5), 0.0, None)
        .unwrap();
    assert_eq!((open.seq, open.position), (1001, 0.0));
    assert!(d
        .gripper_command(builtin::Time::from_nanos(6), 0.1, Some(1001))
        .is_none());
    // Not accepted by the loop (heard last_seq still 1000): sent again with a fresh seq,
    // once GRIPPER_RESEND_S has passed; not before, and not once accepted.
    let t = builtin::Time::from_nanos(7);
    assert!(d.gripper_command(t, 0.5, Some(1000)).is_none());
    let again = d.gripper_command(t, GRIPPER_RESEND_S, Some(1000)).unwrap();
    assert_eq!((again.seq, again.position), (1002, 0.0));
    assert!(d
        .gripper_command(t, 2.0 * GRIPPER_RESEND_S, Some(1002))
        .is_none());
    assert!(d.gripper_command(t, 3.0 * GRIPPER_RESEND_S, None).is_none());
    // The approach subgoal is backed off pregrasp_m along −z_tool.
    let p = d.planned(&Vector3::zeros(), &Matrix3::identity());
    assert!((p - Vector3::new(0.0, 0.0, -cfg.pregrasp_m)).norm() < 1e-12);
    let s = d.state_msg(builtin::Time::from_nanos(7));
    assert_eq!((s.task_seq, s.phase.as_str(), s.job), (7, "approach", 0));
    assert_eq!((s.object.as_str(), s.jobs, s.held), ("cube0", 2, false));
    assert!(d.running());
}
