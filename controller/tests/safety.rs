//! The collision guarantee on random worlds (`rgf_controller::safety`, the CI-sized
//! `rgf-bench safety`): with the deployed settings and the box-goal hold switched off, no
//! collision sphere of the robot enters an obstacle by its own motion, in 300 episodes
//! with position goals (vanilla) and 300 with oriented goals (rgf). The last test is what
//! makes the first two able to fail: the same worlds with the braking governor off.

mod common;

use rgf_controller::app::Setup;
use rgf_controller::safety::{run_batch, world::GoalMode, BatchOptions, Limits, Report};

fn batch(mode: GoalMode, first: u64, episodes: u64, governor: bool) -> Report {
    let setup = Setup::load(&common::repo("deploy/dinova/controller.toml")).expect("deploy");
    let o = BatchOptions {
        first,
        episodes,
        seed: 1,
        mode,
        box_hold: false,
        limits: Limits::Effective,
        governor,
    };
    let r = run_batch(&setup, &o, &mut |_, _| {});
    eprintln!(
        "{mode:?} governor {governor}: {} episodes, {:.0} s simulated, robot-caused contacts {} in {} episodes (deepest {:?}), obstacle-caused {} in {} episodes, min clearance {:.4} m, stall rate {:.3}, HAL faults {}",
        r.episodes,
        r.simulated_s,
        r.robot_caused_contacts,
        r.robot_caused_episodes,
        r.robot_caused_deepest.map(|w| (w.episode, w.contact.depth_m)),
        r.obstacle_caused_contacts,
        r.obstacle_caused_episodes,
        r.min_clearance_m,
        r.stall_rate,
        r.hal_faults
    );
    r
}

#[test]
fn no_robot_caused_penetration_on_300_random_worlds_position_goals() {
    let r = batch(GoalMode::Vanilla, 0, 300, true);
    assert_eq!(
        r.robot_caused_contacts, 0,
        "episodes {:?}, deepest {:?}",
        r.robot_caused_list, r.robot_caused_deepest
    );
}

#[test]
fn no_robot_caused_penetration_on_300_random_worlds_oriented_goals() {
    let r = batch(GoalMode::Rgf, 0, 300, true);
    assert_eq!(
        r.robot_caused_contacts, 0,
        "episodes {:?}, deepest {:?}",
        r.robot_caused_list, r.robot_caused_deepest
    );
}

#[test]
fn without_the_braking_governor_the_robot_drives_into_obstacles() {
    let r = batch(GoalMode::Vanilla, 0, 60, false);
    assert!(
        r.robot_caused_contacts > 0,
        "the same worlds without the governor stay clear: the benchmark tests nothing"
    );
}
