//! The fabric step on states recorded from a closed-loop run (so not one repeated state):
//! the reference's 8-sphere set with 2 obstacles, and the 31-sphere deploy set with its
//! self-collision pairs among 10 and 32 obstacles. `rgf-bench fabrics` prints the same
//! figures as JSON with percentiles.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::SVector;
use rand::SeedableRng;
use rgf_controller::fabrics::{Fabric, FabricData, FabricParams, Goal, Obstacle, State};
use rgf_controller::model::Model;
use rgf_testkit::golden::Golden;
use rgf_testkit::scenario;
use std::hint::black_box;
use std::path::Path;

type Case = (State<9>, usize);

/// 2000 states of a closed-loop run (dt = 0.01 s), a new goal and obstacle set every 200.
fn record(model: &Model<9>, fabric: &Fabric, k: usize) -> (Vec<Case>, Vec<(Goal, Vec<Obstacle>)>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut data = FabricData::new(model);
    let mut st = State {
        q: scenario::random_free_q(model, &mut data.kin, 0.02, &mut rng),
        qd: SVector::zeros(),
    };
    let (mut cases, mut scenes) = (Vec::new(), Vec::new());
    for n in 0..2000 {
        if n % 200 == 0 {
            let gp = scenario::random_goal(&st.q, &mut rng);
            let obs =
                scenario::obstacles_around(model, &mut data.kin, &st.q, &gp, k, 0.02, &mut rng);
            scenes.push((Goal::pose(model, &fabric.params, gp, None), obs));
        }
        let (goal, obs) = scenes.last().unwrap();
        cases.push((st, scenes.len() - 1));
        match fabric.step(model, &mut data, &st, goal, obs, 0.01) {
            Ok(c) => scenario::integrate(&mut st, &c, 0.01),
            Err(_) => st.qd = SVector::zeros(),
        }
    }
    (cases, scenes)
}

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let full: Model<9> = Model::load(&root.join("deploy/dinova/robot.toml")).unwrap();
    let reference = Golden::load(
        &root.join("testdata/golden/golden_obst2.json"),
        &root.join("deploy/dinova"),
    )
    .unwrap()
    .model;
    for (name, model, params, k) in [
        (
            "reference 8 spheres, 2 obstacles",
            &reference,
            FabricParams::reference(),
            2,
        ),
        (
            "full 31 spheres + self pairs, 10 obstacles",
            &full,
            FabricParams::default(),
            10,
        ),
        (
            "full 31 spheres + self pairs, 32 obstacles",
            &full,
            FabricParams::default(),
            32,
        ),
    ] {
        let fabric = Fabric::new(params).unwrap();
        let (cases, scenes) = record(model, &fabric, k);
        let mut data = FabricData::new(model);
        let mut i = 0;
        c.bench_function(&format!("fabric step: {name}"), |b| {
            b.iter(|| {
                let (st, s) = &cases[i % cases.len()];
                i += 1;
                let (goal, obs) = &scenes[*s];
                black_box(fabric.step(model, &mut data, black_box(st), goal, obs, 0.01)).ok();
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
