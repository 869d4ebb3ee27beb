//! FK + Jacobians + J̇q̇ of all collision spheres and the tool frame, per call.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{SVector, Vector3};
use rgf_controller::kinematics::{self, AxisKin, Data, PointKin};
use rgf_controller::model::Model;
use std::hint::black_box;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/dinova/robot.toml");
    let model: Model<9> = Model::load(&path).unwrap();
    let mut data = Data::new(&model);
    let mut pk = PointKin::<9>::default();
    let mut ak = AxisKin::<9>::default();
    let ee = model.ee_frame();
    let q = SVector::<f64, 9>::from_fn(|i, _| 0.1 * i as f64 - 0.3);
    let qd = SVector::<f64, 9>::from_fn(|i, _| 0.05 * i as f64 - 0.2);
    c.bench_function(
        &format!(
            "kinematics: {} spheres + tool (J, J̇q̇)",
            model.spheres().len()
        ),
        |b| {
            b.iter(|| {
                kinematics::forward(&model, &mut data, black_box(&q), black_box(&qd));
                kinematics::spheres(&model, &mut data);
                kinematics::point(&model, &data, ee, &Vector3::zeros(), &mut pk);
                kinematics::axis(&model, &data, ee, &Vector3::z(), &mut ak);
                black_box((&pk, &ak, &data.spheres[0]));
            })
        },
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
