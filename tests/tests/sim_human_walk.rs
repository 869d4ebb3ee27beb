//! rgf-sim system test on the shipped human-walk scene: a person walks around the table,
//! between the robot and the table on every pass, then stops. With the deployed
//! speed-and-separation horizon (`[safety]` of deploy/dinova/planner.toml) the robot keeps
//! out of the person's reach while they walk and grasps after they stop, never touching
//! them; with the horizon at 0 (plan around where the person is now) the same seed sends
//! the robot to the table while the person is still walking.

use rgf_controller::app::Setup;
use rgf_controller::proxies::proxy_spheres;
use rgf_planner::config::NodeConfig;
use rgf_planner::sim::{run, Method, RunResult, Scenario, SimConfig};
use std::path::Path;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

fn run_with(horizon_s: f64, seed: u64) -> RunResult {
    let root = Path::new(ROOT);
    let setup = Setup::load(&root.join("deploy/dinova/controller.toml")).unwrap();
    let sc = Scenario::load(&root.join("deploy/scenarios/human-walk.toml")).unwrap();
    let mut node = NodeConfig::load(&root.join("deploy/dinova/planner.toml")).unwrap();
    node.safety.moving_obstacle_horizon_s = horizon_s;
    let mut cfg = SimConfig::new(node);
    cfg.trace = false;
    let proxies = proxy_spheres(&setup.model);
    run::run(&setup, &proxies, &cfg, &sc.instantiate(seed), Method::Rgf).unwrap()
}

#[test]
fn robot_waits_for_the_walking_person_then_grasps() {
    let safety = NodeConfig::load(&Path::new(ROOT).join("deploy/dinova/planner.toml"))
        .unwrap()
        .safety;
    let seed = 3;
    let r = run_with(safety.moving_obstacle_horizon_s, seed);
    let stop = r.people_stop_s.expect("the scene has a person who stops");
    let bot = &r.robots[0];
    println!(
        "horizon {} s: success {}, person stops at {stop:.2} s, grasp at {:?} s, clearance to the person {:.3} m",
        safety.moving_obstacle_horizon_s, r.success, bot.time_to_grasp_s, bot.min_clearance_obstacles_m
    );
    assert_eq!(r.success, 1, "{bot:?}");
    assert!(bot.min_clearance_obstacles_m > 0.0);
    let t = bot.time_to_grasp_s.unwrap();
    assert!(
        t > stop,
        "grasped at {t} s, before the person stopped at {stop} s"
    );

    let r0 = run_with(0.0, seed);
    let b0 = &r0.robots[0];
    println!(
        "horizon 0 s: success {}, grasp at {:?} s, clearance to the person {:.3} m",
        r0.success, b0.time_to_grasp_s, b0.min_clearance_obstacles_m
    );
    let waited = r0.success == 1 && b0.time_to_grasp_s.is_some_and(|t| t > stop);
    assert!(
        !waited,
        "without the horizon the robot also waited: the scene does not test it"
    );
}
