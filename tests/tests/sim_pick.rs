//! rgf-sim system test of pick and place (`rgf_planner::task`, `rgf_planner::sim::pick`):
//! the task layer, the controller's gripper lane and the mock gripper, end to end.
//!
//! - `pick-place-one`, vanilla seed 1 and RGF seed 2: every object is placed within 2 cm
//!   and 0.1 rad of its place, every job ends placed, no drop, no knock (the objects are
//!   obstacles; only the hand working on one touches it), no collision, the tool home at
//!   the end. RGF seed 2 is the case the preplace mends: carried straight to above its
//!   place, the hand passed over the object set down before it and was pinned there by its
//!   barrier until the carry timed out (docs/pick-and-place.md).
//! - `pick-place-shelf`, RGF seed 1: the three objects placed on the shelf's lower board,
//!   under its upper one, no board touched.
//! - the negative case: the same scene with the places lifted 1 m (out of reach above the
//!   table) places nothing — the first job ends in a carry timeout, reported as such, and
//!   the task stops holding the object (not opening the hand in mid-air: no drop); the run
//!   is not a success.

use rgf_controller::app::Setup;
use rgf_planner::config::NodeConfig;
use rgf_planner::sim::{batch, Method, RunResult, Scenario, SimConfig};
use rgf_planner::task::JobOutcome;
use std::path::Path;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

fn runs(sc: &Scenario, mode: Method, seed: u64, seeds: usize) -> Vec<RunResult> {
    let root = Path::new(ROOT);
    let setup = Setup::load(&root.join("deploy/dinova/controller.toml")).unwrap();
    let node = NodeConfig::load(&root.join("deploy/dinova/planner.toml")).unwrap();
    assert!(node.task.is_some(), "planner.toml configures the task");
    let mut cfg = SimConfig::new(node);
    cfg.trace = false;
    batch::run_batch(&setup, &cfg, sc, mode, seed, seeds, 2, &|| {}).unwrap()
}

fn scene() -> Scenario {
    Scenario::load(&Path::new(ROOT).join("deploy/scenarios/pick-place-one.toml")).unwrap()
}

#[test]
fn one_robot_moves_three_objects_between_tables() {
    let both = [(Method::Vanilla, 1), (Method::Rgf, 2)].map(|(m, seed)| runs(&scene(), m, seed, 1));
    for r in both.iter().flatten() {
        let robot = &r.robots[0];
        let p = robot.pick.as_ref().expect("a pick-and-place robot");
        println!("seed {}: {:?}", r.seed, p.outcomes);
        assert_eq!(p.knocks, 0, "{p:?}");
        assert_eq!(r.success, 1, "seed {}: {p:?}", r.seed);
        assert_eq!((p.objects, p.placed, p.drops), (3, 3, 0), "{p:?}");
        assert!(p.place_error.iter().all(|&(d, a)| d <= 0.02 && a <= 0.1));
        assert_eq!(p.task.retries, 0);
        assert!(
            p.outcomes.iter().all(|o| o.1 == JobOutcome::Placed),
            "{p:?}"
        );
        assert_eq!(p.phase_at_end, None, "the task ended");
        assert!(p.task.home_reached, "home after the last job");
        assert!(robot.min_clearance_m >= 0.0);
        assert_eq!(robot.hal_fault, None);
    }
}

/// Onto a shelf (RGF seed 1): the hand comes in under the upper board, in front of the back
/// panel, and every object is placed; no board or panel is touched (they are in the ground
/// truth like any table), nothing knocked.
#[test]
fn one_robot_places_three_objects_on_a_shelf() {
    let sc =
        Scenario::load(&Path::new(ROOT).join("deploy/scenarios/pick-place-shelf.toml")).unwrap();
    assert_eq!(sc.tables.len(), 4, "a table and a shelf of three boxes");
    let r = &runs(&sc, Method::Rgf, 1, 1)[0];
    let robot = &r.robots[0];
    let p = robot.pick.as_ref().unwrap();
    println!("{:?}", p.outcomes);
    assert_eq!(r.success, 1, "{p:?}");
    assert_eq!(
        (p.objects, p.placed, p.drops, p.knocks),
        (3, 3, 0, 0),
        "{p:?}"
    );
    assert!(robot.min_clearance_table_m >= 0.0);
}

#[test]
fn a_place_out_of_reach_fails_clearly_and_places_nothing() {
    let mut sc = scene();
    sc.duration_s = 90.0;
    for o in sc.objects.iter_mut() {
        if let Some(p) = o.place.as_mut() {
            p[2] += 1.0;
        }
    }
    let r = &runs(&sc, Method::Rgf, 1, 1)[0];
    let p = r.robots[0].pick.as_ref().unwrap();
    println!("{:?}", p.outcomes);
    assert_ne!(r.success, 1);
    assert_eq!(p.placed, 0, "{p:?}");
    assert_eq!(p.outcomes.len(), 1, "{p:?}");
    assert_eq!(format!("{:?}", p.outcomes[0].1), "Timeout(Carry)");
    assert!(p.task.stopped_holding && p.drops == 0, "{p:?}");
    assert!(r.robots[0].min_clearance_m >= 0.0);
}
