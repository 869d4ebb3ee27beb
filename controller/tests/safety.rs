//! The collision property on random worlds (`rgf_controller::safety`, the CI-sized
//! `rgf-bench safety`), with the deployed settings and the box-goal hold switched off:
//! no robot-caused contact at all in 300 episodes with position goals (vanilla) and 300
//! with oriented goals (rgf). Contacts a moving obstacle causes, and unforeseen ones (an
//! obstacle that set off, turned or stopped within the robot's stopping time: outside the
//! guarantee, docs/safety.md) are printed, not asserted. The last test is what makes the
//! others able to fail: the same worlds with the governor off.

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
        limits: Limits::Deployed,
        governor,
    };
    let r = run_batch(&setup, &o, &mut |_, _| {});
    eprintln!(
        "{mode:?} governor {governor}: {} episodes, {:.0} s simulated, robot-caused contacts {} in {} episodes (deepest {:?}), unforeseen {} in {} episodes, obstacle-caused {} in {} episodes, min clearance {:.4} m, stall rate {:.3}, HAL faults {}",
        r.episodes,
        r.simulated_s,
        r.robot_caused_contacts,
        r.robot_caused_episodes,
        r.robot_caused_deepest.map(|w| (w.episode, w.contact.depth_m)),
        r.unforeseen_contacts,
        r.unforeseen_episodes,
        r.obstacle_caused_contacts,
        r.obstacle_caused_episodes,
        r.min_clearance_m,
        r.stall_rate,
        r.hal_faults
    );
    r
}

fn assert_no_robot_caused_contact(r: &Report) {
    assert_eq!(
        r.robot_caused_episodes, 0,
        "robot-caused contacts in episodes {:?}, deepest {:?}",
        r.robot_caused_list, r.robot_caused_deepest
    );
    assert_eq!(r.hal_faults, 0, "{:?}", r.stop_reasons);
}

#[test]
fn no_robot_caused_contact_in_300_random_worlds_position_goals() {
    assert_no_robot_caused_contact(&batch(GoalMode::Vanilla, 0, 300, true));
}

#[test]
fn no_robot_caused_contact_in_300_random_worlds_oriented_goals() {
    assert_no_robot_caused_contact(&batch(GoalMode::Rgf, 0, 300, true));
}

#[test]
fn without_the_braking_governor_the_robot_drives_into_obstacles() {
    let r = batch(GoalMode::Vanilla, 0, 60, false);
    assert!(
        r.robot_caused_episodes > 10,
        "the same worlds without the governor stay clear: the benchmark tests nothing"
    );
}

/// The episodes of the 10 000-episode seed-1 runs (docs/safety.md) that had a robot-caused
/// contact before the governor's lanes followed the reference history and covered the
/// lags between them (2026-12-21): drawn at random like the rest, kept as the cases that
/// once failed. In those runs each of them touched (0.3–12.9 mm).
#[test]
fn the_episodes_that_once_touched_stay_clear() {
    let once = [
        (
            GoalMode::Vanilla,
            [3098, 4472, 4823, 4998, 5367, 5373, 8560, 9703].as_slice(),
        ),
        (
            GoalMode::Rgf,
            [1633, 2827, 4636, 4998, 6334, 7312].as_slice(),
        ),
    ];
    for (mode, episodes) in once {
        for &e in episodes {
            assert_no_robot_caused_contact(&batch(mode, e, 1, true));
        }
    }
}
