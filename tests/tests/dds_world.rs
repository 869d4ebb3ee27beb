//! The experiments over real DDS: `rgf-sim --transport dds` runs every robot's deployed
//! processes (`rgf-controller --hal mock`, `rgf-planner node`) on loopback and scores the run
//! from their published joint states with the simulator's ground truth.
//!
//! Property: on deadlock-2, deadlock-3 and table-far-side (RGF, seeds 1 and 2), over DDS,
//! no run has a collision, a HAL fault, or an input refused or dropped by any controller or
//! planner, and every process ends cleanly on the world's SIGTERM with its report; every
//! robot grasps in at least 5 of the 6 runs (the runs are real time on a loaded CI machine,
//! so one stall is tolerated and printed; the figures over 10 seeds are in
//! docs/one-system.md).
//!
//! Negative cases, so the scoring cannot pass everything: vanilla fabrics on the far side of
//! the table (sent the candidate as the subgoal by the world, as in process) never grasps;
//! and a controller whose mock bus goes off mid-run ends its loop (`hal: …`), which the
//! world reports as that robot's outcome −3.
//!
//! The processes are the shipped ones with the shipped configs (the planner's 80 ms wall
//! budget included), built optimised (`deployed_bin`: the test profile): an unoptimised
//! planner solves some hundred times slower than release and, on a loaded two-core
//! machine, ran out of budget in 62 of 68 cycles of deadlock-3.

use rgf_system_tests::{deployed_bin, repo, ScratchDeploy};
use serde_json::Value;
use std::process::Command;

fn binaries() -> std::path::PathBuf {
    deployed_bin("rgf-controller", "rgf-controller");
    deployed_bin("rgf-planner", "rgf-planner");
    deployed_bin("rgf-sim", "rgf-planner")
}

/// One run at a time: each is a handful of real-time processes, and the tests are about
/// what they do on time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// One run over DDS on `domain`; the whole JSON result with the processes' reports.
fn run(scratch: &ScratchDeploy, domain: u16, scene: &str, mode: &str, seed: u64) -> Value {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let out = Command::new(binaries())
        .current_dir(repo(""))
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("RGF_DDS_NETWORKS", "127.0.0.1")
        .args(["--scenario", &format!("deploy/scenarios/{scene}.toml")])
        .args(["--mode", mode, "--transport", "dds", "--json"])
        .args(["--seed", &seed.to_string()])
        .arg("--config")
        .arg(scratch.path("controller.toml"))
        .arg("--planner-config")
        .arg(scratch.path("planner.toml"))
        .output()
        .expect("run rgf-sim");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{scene} {mode} seed {seed}: rgf-sim failed: {}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{scene}: {e}: {stdout}"))
}

fn u(v: &Value, k: &str) -> u64 {
    v[k].as_u64()
        .unwrap_or_else(|| panic!("{k} missing in {v}"))
}

#[test]
fn shipped_scenes_over_dds() {
    let scratch = ScratchDeploy::new("dds-world");
    let mut not_grasped = Vec::new();
    for (k, scene) in ["deadlock-2", "deadlock-3", "table-far-side"]
        .iter()
        .enumerate()
    {
        for seed in [1, 2] {
            let r = run(&scratch, 71 + k as u16, scene, "rgf", seed);
            let what = format!("{scene} seed {seed}");
            for robot in r["robots"].as_array().unwrap() {
                let ns = robot["namespace"].as_str().unwrap();
                assert!(
                    robot["min_clearance_m"].as_f64().unwrap() >= 0.0,
                    "{what} {ns}: collision: {robot}"
                );
                assert!(
                    robot["hal_fault"].is_null(),
                    "{what} {ns}: HAL fault: {robot}"
                );
                for key in [
                    "controller_rejected_inputs",
                    "controller_obstacles_dropped",
                    "planner_rejected_inputs",
                ] {
                    assert_eq!(u(robot, key), 0, "{what} {ns}: {key}: {robot}");
                }
                assert!(
                    u(robot, "planner_cycles") > 0,
                    "{what} {ns}: no planner report"
                );
            }
            for p in r["processes"].as_array().unwrap() {
                assert_eq!(p["ended_early"], false, "{what}: {p}");
                assert!(p["report"].is_object(), "{what}: no report from {p}");
                assert_eq!(p["exit"], "exit status: 0", "{what}: {p}");
            }
            if r["success"] != 1 {
                eprintln!("{what}: not every robot grasped: {}", r["robots"]);
                not_grasped.push(what);
            }
        }
    }
    assert!(
        not_grasped.len() <= 1,
        "not every robot grasped in {not_grasped:?}"
    );
}

#[test]
fn vanilla_never_reaches_the_far_side_over_dds() {
    let scratch = ScratchDeploy::new("dds-world-vanilla");
    let r = run(&scratch, 74, "table-far-side", "vanilla", 1);
    let robot = &r["robots"][0];
    assert!(robot["time_to_grasp_s"].is_null(), "{robot}");
    assert_eq!(r["success"], -2, "{r}");
    // The world itself sent the candidate: the controller accepted its subgoals.
    let ctrl = &r["processes"][0]["report"]["ros"]["counters"];
    assert!(ctrl["subgoals_accepted"].as_u64().unwrap() > 10, "{ctrl}");
}

#[test]
fn a_hal_fault_ends_the_robot_over_dds() {
    let scratch = ScratchDeploy::new("dds-world-fault");
    scratch.edit(
        "hal.toml",
        "faults = []",
        "faults = [{ at_s = 2.0, kind = \"bus_off\" }]",
    );
    let r = run(&scratch, 75, "table-far-side", "rgf", 1);
    let robot = &r["robots"][0];
    assert_eq!(r["success"], -3, "{r}");
    let fault = robot["hal_fault"].as_str().unwrap();
    assert!(fault.starts_with("hal"), "{fault}");
    assert_eq!(r["processes"][0]["ended_early"], true);
}
