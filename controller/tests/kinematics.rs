//! Kinematics against independent references: published FK poses (three implementations
//! agreeing to 1e-15), central finite differences for Jacobians, and finite differences of
//! J·q̇ along q̇ for the curvature term.

mod common;

use nalgebra::{SVector, Vector3};
use proptest::prelude::*;
use rgf_controller::kinematics::{self, AxisKin, Data, PointKin};
use rgf_controller::model::Model;

type V9 = SVector<f64, 9>;

fn v9(v: &serde_json::Value) -> V9 {
    V9::from_iterator(v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
}

#[test]
fn fk_matches_reference_poses() {
    let model = common::dinova();
    let mut data = Data::new(&model);
    let text = std::fs::read_to_string(common::testdata("robot/fk_reference.json")).unwrap();
    let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    let order: Vec<&str> = doc["joint_order"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    assert_eq!(
        order,
        model
            .joint_names()
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>()
    );
    let poses = doc["poses"].as_object().unwrap();
    assert!(poses.len() >= 4, "expected at least four reference poses");
    for (name, pose) in poses {
        let q = v9(&pose["q"]);
        kinematics::forward(&model, &mut data, &q, &V9::zeros());
        for frame in ["tool_frame", "end_effector_link"] {
            let f = model.frame_index(frame).unwrap();
            let p = data.frame_position(f);
            let r = data.frame_rotation(f);
            let pref = &pose[frame]["position"];
            for i in 0..3 {
                let e = (p[i] - pref[i].as_f64().unwrap()).abs();
                assert!(e <= 1e-9, "{name} {frame} position[{i}] off by {e}");
                for j in 0..3 {
                    let rref = pose[frame]["rotation"][i][j].as_f64().unwrap();
                    let e = (r[(i, j)] - rref).abs();
                    assert!(e <= 1e-9, "{name} {frame} rotation[{i}][{j}] off by {e}");
                }
            }
        }
    }
}

fn random_state(seed: &[f64]) -> (V9, V9) {
    let model = common::dinova();
    let (lo, hi) = (model.lower(), model.upper());
    let q = V9::from_fn(|i, _| {
        let (l, h) = (lo[i].max(-3.0), hi[i].min(3.0));
        l + (h - l) * seed[i]
    });
    let qd = V9::from_fn(|i, _| 2.0 * seed[9 + i] - 1.0);
    (q, qd)
}

/// Relative error of `a` against `b`, scaled by max(1, |b|∞).
fn rel(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
        / scale
}

struct Fixture {
    model: Model<9>,
    data: Data<9>,
}

impl Fixture {
    fn new() -> Self {
        let model = common::dinova();
        let data = Data::new(&model);
        Self { model, data }
    }
    /// Point and axis kinematics of a sphere centre / frame axis at (q, q̇).
    fn pk(&mut self, q: &V9, qd: &V9, frame: usize, p: &Vector3<f64>) -> PointKin<9> {
        kinematics::forward(&self.model, &mut self.data, q, qd);
        let mut out = PointKin::default();
        kinematics::point(&self.model, &self.data, frame, p, &mut out);
        out
    }
    fn ak(&mut self, q: &V9, qd: &V9, frame: usize, e: &Vector3<f64>) -> AxisKin<9> {
        kinematics::forward(&self.model, &mut self.data, q, qd);
        let mut out = AxisKin::default();
        kinematics::axis(&self.model, &self.data, frame, e, &mut out);
        out
    }
}

fn check_point(fx: &mut Fixture, q: &V9, qd: &V9, frame: usize, p: &Vector3<f64>) {
    let h = 1e-6;
    let k = fx.pk(q, qd, frame, p);
    // Velocity from the recursion equals J q̇ (an independent second formula).
    let v = kinematics::point_velocity(&fx.data, frame, p);
    assert!(rel((k.j * qd).as_slice(), v.as_slice()) <= 1e-12);
    // Jacobian vs central differences.
    for c in 0..9 {
        let mut dq = V9::zeros();
        dq[c] = h;
        let fd = (fx.pk(&(q + dq), qd, frame, p).p - fx.pk(&(q - dq), qd, frame, p).p) / (2.0 * h);
        let col = k.j.column(c).into_owned();
        assert!(
            rel(col.as_slice(), fd.as_slice()) <= 1e-6,
            "J col {c}: {col} vs {fd}"
        );
    }
    // J̇q̇ = d/dt (J q̇) along q(t) = q + t q̇ with q̇ held.
    let jp = fx.pk(&(q + qd * h), qd, frame, p).j * qd;
    let jm = fx.pk(&(q - qd * h), qd, frame, p).j * qd;
    let fd = (jp - jm) / (2.0 * h);
    assert!(
        rel(k.jdqd.as_slice(), fd.as_slice()) <= 1e-6,
        "J̇q̇ {} vs {}",
        k.jdqd,
        fd
    );
}

fn check_axis(fx: &mut Fixture, q: &V9, qd: &V9, frame: usize, e: &Vector3<f64>) {
    let h = 1e-6;
    let k = fx.ak(q, qd, frame, e);
    for c in 0..9 {
        let mut dq = V9::zeros();
        dq[c] = h;
        let fd = (fx.ak(&(q + dq), qd, frame, e).e - fx.ak(&(q - dq), qd, frame, e).e) / (2.0 * h);
        let col = k.j.column(c).into_owned();
        assert!(rel(col.as_slice(), fd.as_slice()) <= 1e-6, "axis J col {c}");
    }
    let jp = fx.ak(&(q + qd * h), qd, frame, e).j * qd;
    let jm = fx.ak(&(q - qd * h), qd, frame, e).j * qd;
    let fd = (jp - jm) / (2.0 * h);
    assert!(rel(k.jdqd.as_slice(), fd.as_slice()) <= 1e-6, "axis J̇q̇");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, failure_persistence: None, ..ProptestConfig::default() })]

    /// Every collision sphere, the tool frame and its three axes, at random states.
    #[test]
    fn jacobians_and_curvature_match_finite_differences(
        seed in proptest::collection::vec(0.0f64..1.0, 18),
        which in 0usize..35,
    ) {
        let (q, qd) = random_state(&seed);
        let mut fx = Fixture::new();
        let n_sph = fx.model.spheres().len();
        if which < n_sph {
            let s = fx.model.spheres()[which];
            check_point(&mut fx, &q, &qd, s.frame, &s.center);
        } else if which == n_sph {
            let ee = fx.model.ee_frame();
            check_point(&mut fx, &q, &qd, ee, &Vector3::zeros());
        } else {
            let ee = fx.model.ee_frame();
            let mut e = Vector3::zeros();
            e[(which - n_sph - 1) % 3] = 1.0;
            check_axis(&mut fx, &q, &qd, ee, &e);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]

    /// The poses-only pass is the full pass at rest: every frame's pose bit for bit, and
    /// every velocity and bias acceleration zero.
    #[test]
    fn placements_are_the_full_pass_at_rest(seed in proptest::collection::vec(0.0f64..1.0, 18)) {
        let (q, _) = random_state(&seed);
        let mut fx = Fixture::new();
        let mut rest = Data::new(&fx.model);
        kinematics::forward(&fx.model, &mut rest, &q, &V9::zeros());
        // Start the poses-only pass from a workspace left moving, to see it clears that.
        kinematics::forward(&fx.model, &mut fx.data, &q, &V9::from_element(0.7));
        kinematics::placements(&fx.model, &mut fx.data, &q);
        for f in 0..fx.model.frames().len() {
            let (a, b) = (rest.frame(f), fx.data.frame(f));
            prop_assert_eq!(a.rotation, b.rotation);
            prop_assert_eq!(a.position, b.position);
            for v in [b.omega, b.velocity, b.alpha, b.accel] {
                prop_assert_eq!(v, Vector3::zeros());
            }
        }
    }
}

#[test]
fn spheres_pass_equals_point_calls() {
    let mut fx = Fixture::new();
    let (q, qd) = random_state(&[0.3; 18]);
    kinematics::forward(&fx.model, &mut fx.data, &q, &qd);
    kinematics::spheres(&fx.model, &mut fx.data);
    for (i, s) in fx.model.spheres().iter().enumerate() {
        let mut pk = PointKin::default();
        kinematics::point(&fx.model, &fx.data, s.frame, &s.center, &mut pk);
        assert_eq!(pk.p, fx.data.spheres[i].p);
        assert_eq!(pk.j, fx.data.spheres[i].j);
    }
}

#[test]
fn base_motion_moves_the_tool_rigidly() {
    // Reference pose 'home with the base moved and turned' is checked above; here a second
    // formula: tool(q with base (x, y, yaw)) = Rz(yaw) tool(q with base 0) + (x, y, 0).
    let mut fx = Fixture::new();
    let ee = fx.model.ee_frame();
    let mut q = V9::from_column_slice(&[0.0, 0.0, 0.0, 0.2, -0.3, 1.2, 0.1, -0.9, 0.4]);
    kinematics::forward(&fx.model, &mut fx.data, &q, &V9::zeros());
    let p0 = *fx.data.frame_position(ee);
    q[0] = 1.5;
    q[1] = -0.7;
    q[2] = 0.9;
    kinematics::forward(&fx.model, &mut fx.data, &q, &V9::zeros());
    let rz = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.9);
    let expect = rz * p0 + Vector3::new(1.5, -0.7, 0.0);
    assert!((fx.data.frame_position(ee) - expect).norm() < 1e-12);
}
