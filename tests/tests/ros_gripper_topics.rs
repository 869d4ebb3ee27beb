//! The controller's gripper topics over real DDS: `rgf-controller` (mock HAL, its mock
//! gripper: the real Kortex driver over a simulated GripperActionController) as a process,
//! and this test as the task layer on the same ROS_DOMAIN_ID (loopback only):
//!
//! - a NaN command is refused by the bridge (counted), never reaching the loop;
//! - a close command closes the hand (no object between the fingers: fully, not held) and
//!   `gripper_state` reports it with the command's `seq`; an open command opens it;
//! - a command repeating an old `seq` is refused as out of order.

use rgf_ros::msgs::rgf::{GripperCommand, GripperState, ObstacleArray};
use rgf_ros::msgs::{builtin, std_msgs::Header};
use rgf_ros::node::{qos, RosNode};
use rgf_system_tests::{last_json, Running};
use std::time::{Duration, Instant};

#[test]
fn gripper_commands_in_gripper_state_out_over_dds() {
    let domain = 67;
    let child = Running::deployed(
        "rgf-controller",
        "rgf-controller",
        domain,
        &[
            "--config",
            "deploy/dinova/controller.toml",
            "--hal",
            "mock",
            "--json",
            "--ns",
            "robot1",
            "--duration",
            "14",
        ],
    );
    std::env::set_var("RGF_DDS_NETWORKS", "127.0.0.1");
    let mut node = RosNode::new("robot1", "rgf_test_task", domain).expect("node");
    let cmd = node
        .publisher::<GripperCommand>("gripper_command", qos::reliable(10))
        .unwrap();
    let perception = node
        .publisher::<ObstacleArray>("obstacles", qos::sensor(1))
        .unwrap();
    let states = node
        .subscription::<GripperState>("gripper_state", qos::sensor(1))
        .unwrap();
    let send = |seq: u64, position: f64| {
        cmd.publish(GripperCommand {
            header: Header::new(builtin::Time::now(), ""),
            seq,
            position,
            max_effort: 0.5,
        })
        .expect("publish")
    };
    let mut last: Option<GripperState> = None;
    let mut spin_until = |what: &str, timeout_s: f64, f: &dyn Fn(&GripperState) -> bool| {
        let t0 = Instant::now();
        let mut last_world = Instant::now() - Duration::from_secs(1);
        while t0.elapsed() < Duration::from_secs_f64(timeout_s) {
            if last_world.elapsed() >= Duration::from_millis(100) {
                let _ = perception.publish(ObstacleArray {
                    header: Header::new(builtin::Time::now(), "world"),
                    obstacles: vec![],
                });
                last_world = Instant::now();
            }
            while let Ok(Some((s, _))) = states.take() {
                last = Some(s);
            }
            if last.as_ref().is_some_and(f) {
                return last.clone().unwrap();
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        panic!("{what}: not within {timeout_s} s; last gripper_state {last:?}");
    };
    // The controller is up and publishing.
    let s = spin_until("first gripper_state", 8.0, &|_| true);
    assert!(!s.fault && !s.held, "{s:?}");
    send(1, f64::NAN);
    send(2, 1.0);
    let s = spin_until("closed", 4.0, &|s| s.position > 0.95);
    assert_eq!(s.last_seq, 2, "{s:?}");
    assert!(!s.held, "nothing between the fingers: {s:?}");
    send(2, 0.0); // out of order: refused
    send(3, 0.0);
    let s = spin_until("open", 4.0, &|s| s.position < 0.05 && s.last_seq == 3);
    assert!(!s.moving || s.target == 0.0, "{s:?}");
    // The report.
    let r = last_json(&child.output(Duration::from_secs(20)));
    let c = &r["ros"]["counters"];
    assert_eq!(c["gripper_commands_received"], 4, "{c}");
    assert_eq!(c["gripper_commands_accepted"], 2, "{c}");
    assert_eq!(c["rejected_non_finite"], 1, "{c}");
    assert_eq!(c["rejected_out_of_order"], 1, "{c}");
    assert_eq!(r["gripper"]["commanded"], 2, "{}", r["gripper"]);
    assert!(r["ros"]["gripper_states_published"].as_u64().unwrap() > 100);
}
