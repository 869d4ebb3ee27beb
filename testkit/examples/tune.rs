//! Tuning aid: reach times and success of a parameter set on the standard scenes, so the
//! reference's defaults and ours can be compared on the same seeds.
//!
//! `cargo run --release -p rgf-testkit --example tune -- [reference|default|ours-ref-spheres]
//!  [--seeds N] [--params FILE.toml] [--duration S]`
//!
//! * `reference`: the golden files' 8 link-origin spheres with `FabricParams::reference()`;
//! * `default`: the deploy model's 31 spheres + self pairs with `FabricParams::default()`;
//! * `ours-ref-spheres`: our defaults on the 8-sphere model (same geometry as the reference).
//!
//! `--params` reads the `[fabrics]` table of a TOML file (e.g. deploy/dinova/controller.toml)
//! over the chosen preset's values, so parameters can be iterated without recompiling.
//! Scenes: (1) the 1.7 m free-space reach from a folded arm toward 8 directions, time to
//! 1 cm; (2) `--seeds` reaches through 10 spheres near the straight path (the golden
//! recipe, `scenario::obstacles_near_path`), 30 s each: how many arrive within 1 cm, their
//! times, and the smallest clearance.

use nalgebra::{SVector, Vector3};
use rand::SeedableRng;
use rgf_controller::fabrics::{Fabric, FabricData, FabricParams, Goal};
use rgf_controller::model::Model;
use rgf_testkit::golden::Golden;
use rgf_testkit::scenario;
use std::path::Path;

#[derive(serde::Deserialize)]
struct File {
    #[serde(default)]
    fabrics: Option<toml::Value>,
}

fn overlay(base: FabricParams, path: &str) -> FabricParams {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let f: File = toml::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    let Some(t) = f.fabrics else { return base };
    // Missing keys take `FabricParams::default()` (serde default); the preset only matters
    // when no file is given.
    let _ = base;
    t.try_into()
        .unwrap_or_else(|e| panic!("{path} [fabrics]: {e}"))
}

fn median(v: &mut [f64]) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied()
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let which = args
        .first()
        .filter(|a| !a.starts_with("--"))
        .map(String::as_str)
        .unwrap_or("default");
    let opt = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1).cloned())
    };
    let seeds: u64 = opt("--seeds").and_then(|s| s.parse().ok()).unwrap_or(20);
    let duration: f64 = opt("--duration")
        .and_then(|s| s.parse().ok())
        .unwrap_or(30.0);
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let full: Model<9> = Model::load(&root.join("deploy/dinova/robot.toml")).unwrap();
    let g = Golden::load(
        &root.join("testdata/golden/golden_obst2.json"),
        &root.join("deploy/dinova"),
    )
    .unwrap();
    let (model, mut params) = match which {
        "reference" => (g.model.clone(), FabricParams::reference()),
        "ours-ref-spheres" => (g.model.clone(), FabricParams::default()),
        _ => (full.clone(), FabricParams::default()),
    };
    if let Some(path) = opt("--params") {
        params = overlay(params, &path);
    }
    let fabric = Fabric::new(params).unwrap();
    let mut data = FabricData::new(&model);

    // (1) 1.7 m free-space reaches from a folded arm.
    let q0 = SVector::<f64, 9>::from_column_slice(&[0.0, 0.0, 0.0, 0.0, -0.8, -1.5, 2.0, 0.0, 0.0]);
    rgf_controller::kinematics::forward(&model, &mut data.kin, &q0, &SVector::zeros());
    let tool = *data.kin.frame_position(model.ee_frame());
    let mut free_times = vec![];
    let mut free_fail = 0;
    for k in 0..8 {
        let th = k as f64 * std::f64::consts::TAU / 8.0;
        let dir = Vector3::new(1.5 * th.cos(), 1.5 * th.sin(), -0.35).normalize();
        let goal_pos = tool + dir * 1.7;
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
            duration,
            0.01,
        );
        match r.reached_at {
            Some(t) => free_times.push(t),
            None => free_fail += 1,
        }
        println!(
            "free 1.7 m dir {k}: reached {:?} s, final err {:.4} m, speed {:.1e}, {:?}",
            r.reached_at, r.final_error, r.final_speed, r.error
        );
    }
    let worst = free_times.iter().cloned().fold(0.0, f64::max);
    println!(
        "free 1.7 m: {}/8 within 1 cm, median {:?} s, worst {:.2} s",
        8 - free_fail,
        median(&mut free_times),
        worst
    );

    // (2) 10 spheres near the straight path.
    let mut ok = 0;
    let mut times = vec![];
    let mut coll = 0;
    let mut finals = vec![];
    let mut min_clear = f64::INFINITY;
    for seed in 0..seeds {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let q0 = scenario::random_free_q(&full, &mut data.kin, 0.02, &mut rng);
        let gp = scenario::random_goal(&q0, &mut rng);
        // Obstacles are placed against the 31-sphere model for every variant, so all
        // variants see the same scenes.
        let mut fdata = FabricData::new(&full);
        let obs =
            scenario::obstacles_near_path(&full, &mut fdata.kin, &q0, &gp, 10, 0.05, &mut rng);
        let goal = Goal::pose(&model, &fabric.params, gp, None);
        let r = scenario::run(
            &model, &fabric, &mut data, q0, gp, &goal, &obs, 0.01, duration, 0.01,
        );
        min_clear = min_clear.min(r.min_clearance);
        if r.min_clearance < 0.0 {
            coll += 1;
            println!(
                "  seed {seed}: penetration {:.4} m at {:?}",
                r.min_clearance, r.min_leaf
            );
        }
        finals.push(r.final_error);
        if let Some(t) = r.reached_at {
            ok += 1;
            times.push(t);
        } else {
            println!(
                "  seed {seed}: final err {:.3} clearance {:.4} ({:?}) {:?}",
                r.final_error, r.min_clearance, r.min_leaf, r.error
            );
        }
    }
    println!(
        "10 spheres: reached {ok}/{seeds} within {duration} s, penetrating runs {coll}, \
         median t {:?}, median final err {:.3} m, min clearance {:.4} m",
        median(&mut times),
        median(&mut finals).unwrap_or(f64::NAN),
        min_clear
    );
}
