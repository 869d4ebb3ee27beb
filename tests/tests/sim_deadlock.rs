//! rgf-sim system test: on the shipped deadlock-2 scenario, RGF (planner-adapted grasps)
//! must beat vanilla fabrics (fixed grasp candidates) over the same seeds, and never
//! collide more. Small batch, bounded time.

use rgf_controller::app::Setup;
use rgf_planner::config::NodeConfig;
use rgf_planner::sim::{batch, Method, Scenario, SimConfig};
use std::path::Path;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

#[test]
fn rgf_beats_vanilla_on_deadlock_2() {
    let setup = Setup::load(&Path::new(ROOT).join("deploy/dinova/controller.toml")).unwrap();
    let sc = Scenario::load(&Path::new(ROOT).join("deploy/scenarios/deadlock-2.toml")).unwrap();
    let node = NodeConfig::load(&Path::new(ROOT).join("deploy/dinova/planner.toml")).unwrap();
    let mut cfg = SimConfig::new(node);
    cfg.trace = false;
    let n = 6;
    let van = batch::run_batch(&setup, &cfg, &sc, Method::Vanilla, 0, n, 2, &|| {}).unwrap();
    let rgf = batch::run_batch(&setup, &cfg, &sc, Method::Rgf, 0, n, 2, &|| {}).unwrap();
    // The drivers never refuse a command: no run ends in a HAL fault.
    let faults = |r: &[rgf_planner::sim::RunResult]| r.iter().filter(|x| x.success == -3).count();
    assert_eq!((faults(&van), faults(&rgf)), (0, 0), "HAL faults");
    let ok = |r: &[rgf_planner::sim::RunResult]| r.iter().filter(|x| x.success == 1).count();
    let coll = |r: &[rgf_planner::sim::RunResult]| r.iter().filter(|x| x.success == -1).count();
    assert_eq!(van.len(), n);
    assert_eq!(rgf.len(), n);
    assert!(
        ok(&rgf) > ok(&van),
        "rgf {} / vanilla {} successes of {n}",
        ok(&rgf),
        ok(&van)
    );
    assert!(coll(&rgf) <= coll(&van), "rgf collided more often");
}

#[test]
fn scenario_errors_name_the_field() {
    let e = Scenario::from_toml_str("duration_s = 1\n[[robot]]\nnamespace = \"r\"\n", "bad.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.toml"), "{e}");
}
