//! The shipped scene families (`deploy/scenarios/family-*.toml`, issue #17): each seed draws
//! its own whole layout, the same one every time, and only layouts in which every robot has
//! a witness grasp are kept. The witness is checked here with an independent forward pass
//! (tool at the grasp point, its free axis aligned, the approach inside the interval) and
//! the robot's spheres against the table box by brute force. And a drawn layout is a scene
//! the simulator runs: two robots side by side both grasp in RGF, touching nothing.

use nalgebra::{SVector, Vector3};
use rgf_controller::kinematics::{self, Data};
use rgf_planner::sim::{run, Method, Scenario, SimConfig};
use rgf_system_tests::{repo, setup};

const FAMILIES: [&str; 5] = [
    "family-side-by-side",
    "family-three-along-side",
    "family-deep-table",
    "family-person-standing",
    "family-person-pacing",
];

fn family(name: &str) -> Scenario {
    Scenario::load(&repo(&format!("deploy/scenarios/{name}.toml"))).unwrap()
}

#[test]
fn every_family_draws_a_layout_per_seed_with_a_checked_witness() {
    let s = setup();
    let arm0 = s.hal.mock.arm.initial_positions;
    let m = &s.model;
    let mut data = Data::new(m);
    for name in FAMILIES {
        let sc = family(name);
        let mut widths = Vec::new();
        for seed in 1..=8u64 {
            let a = sc.scene(m, arm0, seed).unwrap();
            let b = sc.scene(m, arm0, seed).unwrap();
            assert_eq!(
                a.witnesses, b.witnesses,
                "{name} seed {seed}: not reproducible"
            );
            assert_eq!(
                a.robots.len(),
                a.witnesses.len(),
                "{name}: a witness per robot"
            );
            let t = &a.tables[0];
            widths.push(t.half_extents.x);
            for (r, w) in a.robots.iter().zip(&a.witnesses) {
                let o = &a.objects[r.object];
                let q = SVector::<f64, 9>::from(*w);
                kinematics::forward(m, &mut data, &q, &SVector::zeros());
                kinematics::spheres(m, &mut data);
                let (p, rot) = (
                    *data.frame_position(m.ee_frame()),
                    *data.frame_rotation(m.ee_frame()),
                );
                assert!(
                    (p - o.position).norm() < 2e-3,
                    "{name} seed {seed}: tool {p}"
                );
                assert!(rot.column(0).dot(&o.rotation.column(0)) > 1.0 - 1e-5);
                let theta = rot
                    .column(2)
                    .dot(&o.rotation.column(2))
                    .clamp(-1.0, 1.0)
                    .acos();
                assert!(theta >= o.angle[0] - 3e-3 && theta <= o.angle[1] + 3e-3);
                for (i, sp) in m.spheres().iter().enumerate() {
                    let x = data.spheres[i].p - t.center;
                    let out = Vector3::from_fn(|k, _| (x[k].abs() - t.half_extents[k]).max(0.0));
                    assert!(
                        out.norm() > sp.radius,
                        "{name} seed {seed}: sphere {i} in the table"
                    );
                }
            }
        }
        // Whole layouts, not one layout jittered: the table differs between seeds.
        let spread = widths.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - widths.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(spread > 0.05, "{name}: table half length spread {spread} m");
    }
}

#[test]
fn a_drawn_side_by_side_layout_is_grasped_by_both_robots() {
    let s = setup();
    let sc = family("family-side-by-side");
    let node = rgf_planner::config::NodeConfig::load(&repo("deploy/dinova/planner.toml")).unwrap();
    let mut cfg = SimConfig::new(node);
    cfg.trace = false;
    let proxies = rgf_controller::proxies::proxy_spheres(&s.model);
    let scene = sc
        .scene(&s.model, s.hal.mock.arm.initial_positions, 2)
        .unwrap();
    let r = run::run(&s, &proxies, &cfg, &scene, Method::Rgf).unwrap();
    for b in &r.robots {
        println!(
            "{}: grasp at {:?} s, min clearance {:.3} m",
            b.namespace, b.time_to_grasp_s, b.min_clearance_m
        );
        assert!(b.time_to_grasp_s.is_some(), "{} did not grasp", b.namespace);
        assert!(b.min_clearance_m > 0.0, "{} touched something", b.namespace);
    }
}
