//! The collision property on random worlds (`rgf_controller::safety`, the CI-sized
//! `rgf-bench safety`), with the deployed settings and the box-goal hold switched off.
//! The goal is no robot-caused contact at all; it is NOT reached yet (issue #14): of 300
//! episodes, 4 with position goals (vanilla) and 10 with oriented goals (rgf) still have
//! one (before the joint-space governor: 16–18 % of episodes). These tests hold that line
//! (the counts are deterministic for the seed) until the remaining causes are found; the
//! last test is what makes them able to fail: the same worlds with the governor off.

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
fn at_most_4_of_300_random_worlds_with_a_robot_caused_contact_position_goals() {
    let r = batch(GoalMode::Vanilla, 0, 300, true);
    assert!(
        r.robot_caused_episodes <= 4,
        "episodes {:?}, deepest {:?}",
        r.robot_caused_list,
        r.robot_caused_deepest
    );
}

#[test]
fn at_most_10_of_300_random_worlds_with_a_robot_caused_contact_oriented_goals() {
    let r = batch(GoalMode::Rgf, 0, 300, true);
    assert!(
        r.robot_caused_episodes <= 10,
        "episodes {:?}, deepest {:?}",
        r.robot_caused_list,
        r.robot_caused_deepest
    );
}

#[test]
fn without_the_braking_governor_the_robot_drives_into_obstacles() {
    let r = batch(GoalMode::Vanilla, 0, 60, false);
    assert!(
        r.robot_caused_episodes > 10,
        "the same worlds without the governor stay clear: the benchmark tests nothing"
    );
}
