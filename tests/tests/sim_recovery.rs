//! rgf-sim system test of recovery ([`rgf_planner::recovery`]): no robot holds for ever.
//!
//! A person stands 0.5 m before the table on the robot's straight approach
//! (`person-standing-0.5`). For most draws the planner finds no plan from where the robot
//! starts, every cycle. Without `[recovery]` (the negative case) the robot holds where it
//! starts for the whole run: no plan, nothing sent, the tool does not move. With the
//! deployed `[recovery]` the robot goes relaxed after `after_s` and the fabric alone drives
//! it toward the candidate. In both, nothing is touched.

use rgf_controller::app::Setup;
use rgf_planner::config::NodeConfig;
use rgf_planner::sim::{batch, Method, RunResult, Scenario, SimConfig};
use std::path::Path;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
/// Seed 1's first two draws: the planner finds no plan from the start in either.
const SEEDS: usize = 2;

fn runs(recovery: bool) -> Vec<RunResult> {
    let root = Path::new(ROOT);
    let setup = Setup::load(&root.join("deploy/dinova/controller.toml")).unwrap();
    let sc = Scenario::load(&root.join("deploy/scenarios/person-standing-0.5.toml")).unwrap();
    let mut node = NodeConfig::load(&root.join("deploy/dinova/planner.toml")).unwrap();
    assert!(node.recovery.is_some(), "planner.toml configures recovery");
    if !recovery {
        node.recovery = None;
    }
    let mut cfg = SimConfig::new(node);
    cfg.trace = false;
    batch::run_batch(&setup, &cfg, &sc, Method::Rgf, 1, SEEDS, 2, &|| {}).unwrap()
}

#[test]
fn a_robot_without_a_plan_moves_on_instead_of_holding_for_ever() {
    let (held, moved) = (runs(false), runs(true));
    for (h, m) in held.iter().zip(&moved) {
        let (h, m) = (&h.robots[0], &m.robots[0]);
        println!(
            "without: {} of {} cycles failed, tool path {:.3} m; with: relaxed {}, yields {}, \
             tool path {:.3} m, success {}",
            h.planner_failures,
            h.planner_cycles,
            h.ee_path_length_m,
            m.recovery.relaxed,
            m.recovery.yields,
            m.ee_path_length_m,
            m.success
        );
        // The negative case: every cycle failed and the robot never went anywhere.
        assert_eq!(h.planner_failures, h.planner_cycles, "a draw with a plan");
        assert_eq!(h.recovery, Default::default());
        assert!(h.ee_path_length_m < 0.05, "{}", h.ee_path_length_m);
        // With recovery it goes relaxed and moves toward the grasp.
        assert!(m.recovery.relaxed >= 1, "{:?}", m.recovery);
        assert!(m.ee_path_length_m > 0.3, "{}", m.ee_path_length_m);
        assert!(h.min_clearance_m >= 0.0 && m.min_clearance_m >= 0.0);
        assert_eq!(m.robot_caused_contacts, 0);
    }
}
