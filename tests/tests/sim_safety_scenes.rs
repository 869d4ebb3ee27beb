//! rgf-sim system test on issue #14's two scenes, vanilla and RGF: a person standing before
//! the table beside the robot's approach (`person-before-table`), and a grasp pose that
//! needs a link through the table top (`link-through-box`). No collision sphere of the
//! robot may touch anything in any run (clearance ≥ 0, `success` ≠ −1), in both modes.
//! The last test is what makes the others able to fail: the same runs with the braking
//! governor off.

use rgf_controller::app::Setup;
use rgf_planner::config::NodeConfig;
use rgf_planner::sim::{batch, Method, RunResult, Scenario, SimConfig};
use std::path::Path;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
const SEEDS: u64 = 4;

fn runs(scene: &str, mode: Method, governor: bool) -> Vec<RunResult> {
    let root = Path::new(ROOT);
    let mut setup = Setup::load(&root.join("deploy/dinova/controller.toml")).unwrap();
    setup.loaded.config.rt.braking_governor = governor;
    let sc = Scenario::load(&root.join(format!("deploy/scenarios/{scene}.toml"))).unwrap();
    let node = NodeConfig::load(&root.join("deploy/dinova/planner.toml")).unwrap();
    let mut cfg = SimConfig::new(node);
    cfg.trace = false;
    batch::run_batch(&setup, &cfg, &sc, mode, 1, SEEDS as usize, 2, &|| {}).unwrap()
}

fn min_clearance(r: &[RunResult]) -> f64 {
    r.iter()
        .flat_map(|x| x.robots.iter().map(|b| b.min_clearance_m))
        .fold(f64::INFINITY, f64::min)
}

fn check(scene: &str, modes: &[Method]) {
    for &mode in modes {
        let r = runs(scene, mode, true);
        let c = min_clearance(&r);
        let ok = r.iter().filter(|x| x.success == 1).count();
        println!("{scene} {mode:?}: {ok}/{SEEDS} grasped, min clearance {c:.4} m");
        assert_eq!(r.len(), SEEDS as usize);
        assert!(c >= 0.0, "{scene} {mode:?}: clearance {c:.4} m");
        assert!(r.iter().all(|x| x.success != -1));
    }
}

#[test]
fn person_before_table_is_never_touched_by_vanilla_fabrics() {
    check("person-before-table", &[Method::Vanilla]);
}

#[test]
fn person_before_table_is_never_touched_with_rgf() {
    check("person-before-table", &[Method::Rgf]);
}

#[test]
fn a_pose_through_the_table_is_never_pursued_into_it() {
    check("link-through-box", &[Method::Vanilla, Method::Rgf]);
}

#[test]
fn without_the_braking_governor_the_scenes_end_in_contact() {
    for scene in ["person-before-table", "link-through-box"] {
        let c = [Method::Vanilla, Method::Rgf]
            .into_iter()
            .map(|m| min_clearance(&runs(scene, m, false)))
            .fold(f64::INFINITY, f64::min);
        println!("{scene} without the governor: min clearance {c:.4} m");
        assert!(
            c < 0.0,
            "{scene}: clear without the governor too ({c:.4} m): the scene tests nothing"
        );
    }
}
