//! Interop with an independent DDS implementation: Eclipse Cyclone DDS (the `cyclonedds`
//! PyPI package, what `rmw_cyclonedds` is built on) with ROS 2 topic and type naming
//! (`rt/<ns>/<topic>`, `pkg::msg::dds_::Name_`). The Cyclone peer (`ros_cyclone_peer.py`)
//! receives our `sensor_msgs/JointState`, `geometry_msgs/PoseStamped`,
//! `rgf_msgs/CollisionSpheres` and `diagnostic_msgs/DiagnosticArray`, and sends
//! `rgf_msgs/Subgoal`s that the controller accepts and tracks and grasp candidates
//! (`geometry_msgs/PoseStamped`) that the planner accepts.
//!
//! Needs `python3` with `cyclonedds` (`pip install cyclonedds`); without it the test is
//! skipped, except under CI (`CI` set), where it fails.

use rgf_system_tests::{deployed_bin, last_json, python_peer, repo};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn bin(name: &str) -> std::path::PathBuf {
    deployed_bin(name, name)
}

fn wait(mut c: std::process::Child, timeout: Duration, what: &str) -> String {
    let t0 = Instant::now();
    while c.try_wait().unwrap().is_none() {
        if t0.elapsed() > timeout {
            let _ = c.kill();
            let _ = c.wait();
            panic!("{what} did not exit within {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut s = String::new();
    use std::io::Read;
    c.stdout.take().unwrap().read_to_string(&mut s).unwrap();
    s
}

#[test]
fn cyclone_dds_peer_talks_to_controller_and_planner() {
    if !python_peer("cyclonedds.domain", "cyclonedds") {
        return;
    }
    let domain = "64";
    let lo = r#"<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="lo"/></Interfaces></General></Domain></CycloneDDS>"#;
    let spawn = |c: &mut Command| {
        c.env("ROS_DOMAIN_ID", domain)
            .env("RGF_DDS_NETWORKS", "127.0.0.1")
            .env("CYCLONEDDS_URI", lo)
            .current_dir(repo(""))
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn")
    };
    let ctl = spawn(Command::new(bin("rgf-controller")).args([
        "--config",
        "deploy/dinova/controller.toml",
        "--ns",
        "robot1",
        "--duration",
        "14",
        "--json",
    ]));
    // A planner in its own namespace: it gets the Cyclone peer's candidates (no robot there,
    // so it never plans, and the controller's only subgoal source is the Cyclone peer).
    let pl = spawn(Command::new(bin("rgf-planner")).args([
        "node",
        "--config",
        "deploy/dinova/planner.toml",
        "--ns",
        "cand",
        "--duration",
        "14",
        "--json",
    ]));
    let goal = "1.0,0.4,0.6";
    let peer = spawn(Command::new("python3").args([
        repo("tests/tests/ros_cyclone_peer.py").to_str().unwrap(),
        "robot1",
        "10",
        goal,
        "cand",
    ]));
    let p = last_json(&wait(peer, Duration::from_secs(30), "cyclone peer"));
    let c = last_json(&wait(ctl, Duration::from_secs(30), "rgf-controller"));
    let n = last_json(&wait(pl, Duration::from_secs(30), "rgf-planner"));
    eprintln!("cyclone peer: {p}");
    eprintln!("controller ros: {}", c["ros"]);
    eprintln!("planner: {n}");
    // Cyclone received each of our topics, with the right content.
    for t in [
        "joint_states",
        "ee_pose",
        "collision_spheres",
        "diagnostics",
    ] {
        assert!(
            p["seen"][t].as_u64().unwrap() > 0,
            "Cyclone saw no {t}: {p}"
        );
    }
    assert_eq!(p["joint_names"][0], "base_x");
    assert_eq!(p["joint_names"].as_array().unwrap().len(), 9);
    assert_eq!(p["ee_frame"], "world");
    assert_eq!(p["spheres_robot"], "robot1");
    assert_eq!(p["diag_name"], "robot1/rgf_controller: loop");
    // We accepted Cyclone's subgoals and tracked them.
    let sent = p["subgoals_sent"].as_u64().unwrap();
    let accepted = c["ros"]["counters"]["subgoals_accepted"].as_u64().unwrap();
    assert!(
        sent >= 50 && accepted * 10 >= sent * 9,
        "sent {sent}, accepted {accepted}"
    );
    assert_eq!(c["ros"]["counters"]["rejected_out_of_order"], 0);
    // Cyclone's perception (rgf_msgs/ObstacleArray) decoded and accepted: the robot was not
    // held for stale perception.
    let obs = c["ros"]["counters"]["obstacles_accepted"].as_u64().unwrap();
    assert!(
        obs * 10 >= sent * 9,
        "sent {sent}, obstacle arrays accepted {obs}"
    );
    // (at most the first few ticks, before the first array arrives)
    assert!(c["perception_stale_ticks"].as_u64().unwrap() <= 10, "{c}");
    assert!(c["final_ee_error_m"].as_f64().unwrap() < 0.01, "{c}");
    // The planner accepted Cyclone's grasp candidates.
    assert!(n["candidates_received"].as_u64().unwrap() > 0, "{n}");
    assert_eq!(n["rejected_inputs"], 0);
}
