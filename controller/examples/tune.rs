//! Tuning aid: reach time and success of a parameter set on the standard scenes.
//! `cargo run --release -p rgf-controller --example tune -- [reference|default] [seeds]`

use nalgebra::{SVector, Vector3};
use rand::SeedableRng;
use rgf_controller::fabrics::{Fabric, FabricData, FabricParams, Goal};
use rgf_controller::golden::Golden;
use rgf_controller::model::Model;
use rgf_controller::scenario;
use std::path::Path;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map(String::as_str).unwrap_or("default");
    let seeds: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(20);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let full: Model<9> = Model::load(&root.join("deploy/dinova/robot.toml")).unwrap();
    let g = Golden::load(
        &root.join("../shared/reference/golden/golden_obst2.json"),
        &root.join("deploy/dinova"),
    )
    .unwrap();
    let (model, params) = match which {
        "reference" => (g.model.clone(), FabricParams::reference()),
        "default-ref-spheres" => (g.model.clone(), FabricParams::default()),
        _ => (full.clone(), FabricParams::default()),
    };
    let fabric = Fabric::new(params).unwrap();
    let mut data = FabricData::new(&model);
    let q0 = SVector::<f64, 9>::from_column_slice(&[0.0, 0.0, 0.0, 0.0, -0.8, -1.5, 2.0, 0.0, 0.0]);
    rgf_controller::kinematics::forward(&model, &mut data.kin, &q0, &SVector::zeros());
    let tool = *data.kin.frame_position(model.ee_frame());
    let goal_pos = tool + Vector3::new(1.5, 0.7, -0.35).normalize() * 1.7;
    let goal = Goal::pose(&model, &fabric.params, goal_pos, None);
    let r = scenario::run(
        &model,
        &fabric,
        &mut data,
        q0,
        goal_pos,
        &goal,
        &[],
        0.01,
        30.0,
        0.01,
    );
    println!(
        "free 1.7 m: reached {:?} s, final err {:.4} m, speed {:.2e}, err {:?}",
        r.reached_at, r.final_error, r.final_speed, r.error
    );
    let mut ok = 0;
    let mut times = vec![];
    let mut coll = 0;
    for seed in 0..seeds {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let q0 = scenario::random_q(&model, &mut rng);
        let gp = scenario::random_goal(&q0, &mut rng);
        let obs =
            scenario::obstacles_near_path(&model, &mut data.kin, &q0, &gp, 10, 0.05, &mut rng);
        let goal = Goal::pose(&model, &fabric.params, gp, None);
        let r = scenario::run(
            &model, &fabric, &mut data, q0, gp, &goal, &obs, 0.01, 30.0, 0.01,
        );
        if r.min_clearance < 0.0 {
            coll += 1;
        }
        if let Some(t) = r.reached_at {
            ok += 1;
            times.push(t);
        } else {
            println!(
                "  seed {seed}: final err {:.3} clearance {:.3} {:?}",
                r.final_error, r.min_clearance, r.error
            );
        }
    }
    times.sort_by(f64::total_cmp);
    println!(
        "10 spheres: reached {ok}/{seeds}, collisions {coll}, median t {:?}",
        times.get(times.len() / 2)
    );
}
