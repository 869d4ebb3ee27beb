//! Fuzz the planner node's inputs (the CDR of pose and grasp candidates, obstacles, peer
//! spheres through its conversions): the body is `rgf_planner::fuzzing::planner_inputs`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rgf_planner::config::NodeConfig;
use rgf_planner::cycle::PlannerCycle;
use std::path::Path;
use std::sync::Mutex;

/// The deployed planner.toml (its `robot` resolves beside it).
const PLANNER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../deploy/dinova/planner.toml");

static CYCLE: Mutex<Option<PlannerCycle>> = Mutex::new(None);

fuzz_target!(|data: &[u8]| {
    let mut g = CYCLE.lock().unwrap_or_else(|e| e.into_inner());
    let c = g.get_or_insert_with(|| {
        let cfg = NodeConfig::load(Path::new(PLANNER)).expect("deployed planner.toml");
        PlannerCycle::new(&cfg, "robot0", &["robot1".into()]).expect("planner cycle")
    });
    rgf_planner::fuzzing::planner_inputs(c, data);
});
