//! Zero heap allocations in the cyclic kinematics calls, proven with a counting global
//! allocator, counting this thread's allocations only (the harness's threads may allocate
//! meanwhile on a loaded machine).

mod common;

use nalgebra::{SVector, Vector3};
use rgf_controller::kinematics::{self, AxisKin, Data, PointKin};
use rgf_hal::alloc_count::{count_this_thread as count, CountingAlloc};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

#[test]
fn kinematics_does_not_allocate() {
    let model = common::dinova();
    let mut data = Data::new(&model);
    let mut pk = PointKin::<9>::default();
    let mut ak = AxisKin::<9>::default();
    let ee = model.ee_frame();
    let before = count();
    let mut acc = 0.0;
    for k in 0..1000 {
        let t = k as f64 * 1e-3;
        let q = SVector::<f64, 9>::from_fn(|i, _| (t + i as f64).sin());
        let qd = SVector::<f64, 9>::from_fn(|i, _| (t * 2.0 + i as f64).cos());
        kinematics::forward(&model, &mut data, &q, &qd);
        kinematics::spheres(&model, &mut data);
        kinematics::point(&model, &data, ee, &Vector3::zeros(), &mut pk);
        kinematics::axis(&model, &data, ee, &Vector3::z(), &mut ak);
        acc += pk.p.x + ak.e.z + data.spheres[30].jdqd.y;
    }
    let after = count();
    assert!(acc.is_finite());
    assert_eq!(
        after - before,
        0,
        "kinematics allocated {} times",
        after - before
    );
}
