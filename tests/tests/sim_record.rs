//! `rgf-sim --record`: the MCAP file of a deadlock-2 run is read back by Foxglove's own MCAP
//! reader and ROS 2 decoder (Python `mcap`, `mcap-ros2-support`; tests/tests/check_mcap.py)
//! and what they decode must be the run that was recorded: every tick of every robot, the
//! same joint positions, tool poses and times.
//!
//! Needs `python3` with `mcap` and `mcap-ros2-support` (`pip install mcap
//! mcap-ros2-support`); without them the test is skipped, except under CI (`CI` set), where
//! it fails.

use rgf_controller::app::Setup;
use rgf_controller::proxies::proxy_spheres;
use rgf_planner::config::NodeConfig;
use rgf_planner::sim::{record, run, Method, Scenario, SimConfig};
use rgf_system_tests::{last_json, python_peer};
use std::path::Path;
use std::process::Command;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

/// A JSON array of numbers.
fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

#[test]
fn recording_decodes_with_foxglove_libraries_as_the_run() {
    if !python_peer("mcap.reader, mcap_ros2.decoder", "mcap mcap-ros2-support") {
        return;
    }
    let root = Path::new(ROOT);
    let setup = Setup::load(&root.join("deploy/dinova/controller.toml")).unwrap();
    let sc = Scenario::load(&root.join("deploy/scenarios/deadlock-2.toml")).unwrap();
    let scene = sc.instantiate(1);
    let node = NodeConfig::load(&root.join("deploy/dinova/planner.toml")).unwrap();
    let proxies = proxy_spheres(&setup.model);
    let r = run::run(&setup, &proxies, &SimConfig::new(node), &scene, Method::Rgf).unwrap();
    let dir = std::env::temp_dir().join(format!("rgf-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("run.mcap");
    record::write(&file, &setup.model, &scene, &r).unwrap();

    let out = Command::new("python3")
        .arg(root.join("tests/tests/check_mcap.py"))
        .arg(&file)
        .output()
        .unwrap();
    std::fs::remove_dir_all(&dir).ok();
    assert!(
        out.status.success(),
        "check_mcap.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = last_json(&String::from_utf8_lossy(&out.stdout));

    assert_eq!(v["schemas"]["sensor_msgs/msg/JointState"], "ros2msg");
    assert_eq!(
        v["topics"]["/scene/markers"],
        "visualization_msgs/msg/MarkerArray"
    );
    let names: Vec<String> = setup.model.joint_names().to_vec();
    for (robot, trace) in scene.robots.iter().zip(&r.trace) {
        let ns = &robot.namespace;
        let js = format!("/{ns}/joint_states");
        let pose = format!("/{ns}/ee_pose");
        assert_eq!(v["topics"][&js], "sensor_msgs/msg/JointState");
        assert_eq!(v["counts"][&js], trace.len(), "{js}: one message per tick");
        assert_eq!(v["counts"][&pose], trace.len(), "{pose}");
        let last = trace.last().unwrap();
        let q = floats(&v["last"][&js]["position"]);
        assert_eq!(q, last.q.to_vec(), "{js}: last positions");
        let got_names: Vec<String> = v["last"][&js]["name"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_str().unwrap().to_string())
            .collect();
        assert_eq!(got_names, names);
        let ee = floats(&v["last"][&pose]["position"]);
        assert_eq!(ee, last.ee.to_vec(), "{pose}: last tool position");
    }
    // Stamps: 1 s after the epoch plus simulated time.
    let end = r.trace[0].last().unwrap().t;
    assert_eq!(
        v["end_time_ns"].as_u64().unwrap(),
        1_000_000_000 + (end * 1e9).round() as u64
    );
    let markers = v["counts"]["/scene/markers"].as_u64().unwrap();
    assert_eq!(
        markers,
        r.trace[0].len().div_ceil(5) as u64,
        "markers at 5 Hz"
    );
    println!(
        "decoded {} joint states per robot, {markers} marker arrays, end {:.2} s",
        r.trace[0].len(),
        end
    );
}
