//! The planner checked against independent kinematics: rgf-testkit's [`ChainModel`], an
//! URDF chain sharing no code with the controller's model the planner runs on. Until
//! rgf-testkit these were the planner's own tests, in the modules named here (the unit
//! tests of `controller_kin`, `guess` and `receding`, and `tests/dev_problems.rs`).

#[path = "../../planner-offboard/tests/common/mod.rs"]
mod common;

use rgf_planner::kin::DINOVA_URDF;
use rgf_testkit::chain::ChainModel;

/// The controller's kinematics (the solver's model) and the independent chain agree.
mod controller_kin {
    use super::*;
    use nalgebra::Vector3;
    use rand::{Rng, SeedableRng};
    use rgf_planner::controller_kin::ControllerKin;
    use rgf_planner::kin::{Config, Jac3, Kinematics};

    /// The controller's kinematics and rgf-testkit's independent URDF chain agree.
    #[test]
    fn agrees_with_independent_chain() {
        let mut a = ControllerKin::dinova().unwrap();
        let mut b = ChainModel::from_urdf_str(DINOVA_URDF).unwrap();
        assert_eq!(a.lower(), b.lower());
        assert_eq!(a.upper(), b.upper());
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..20 {
            let q: Config = std::array::from_fn(|_| rng.random_range(-2.0..2.0));
            a.update(&q);
            b.update(&q);
            for name in ["chassis_link", "upper_wrist_link", "tool_frame"] {
                let (fa, fb) = (a.frame_index(name).unwrap(), b.frame_index(name).unwrap());
                let (mut pa, mut ja, mut pb, mut jb) = (
                    Vector3::zeros(),
                    Jac3::zeros(),
                    Vector3::zeros(),
                    Jac3::zeros(),
                );
                a.point(fa, &mut pa, &mut ja);
                b.point(fb, &mut pb, &mut jb);
                assert!((pa - pb).norm() < 1e-9 && (ja - jb).norm() < 1e-9, "{name}");
                let (mut wa, mut wb) = (Jac3::zeros(), Jac3::zeros());
                a.joint_axes(fa, &mut wa);
                b.joint_axes(fb, &mut wb);
                assert!((wa - wb).norm() < 1e-9, "{name} axes");
                assert!((a.rotation(fa) - b.rotation(fb)).norm() < 1e-9);
            }
        }
    }
}

/// The initial guesses' geometry.
mod guess {
    use super::*;
    use nalgebra::Vector3;
    use rgf_planner::guess::{facing_theta, rotated_approach, ARM_REACH, REACH_XY};
    use rgf_planner::kin::{Kinematics, NQ};
    use rgf_planner::nlp::GraspNlp;

    fn upright_far_side(angle: [f64; 2]) -> GraspNlp {
        // Robot at x = −1.6 facing +x; an upright object at the origin whose candidate
        // approaches from the far side (z_g = −x, free axis x_g = +z).
        let v = serde_json::json!({
            "format": "rgf-grasp-problem/1", "waypoints": 5,
            "q_start": [-1.6, 0.0, 0.0, 0.0, -0.28, 1.3, 0.0, 0.0, 0.0],
            "grasp": {"position": [0.0, 0.0, 0.55],
                      "orientation": [0.0, -std::f64::consts::FRAC_1_SQRT_2, 0.0, std::f64::consts::FRAC_1_SQRT_2],
                      "align_axis": "x", "approach_axis": "z", "angle": angle},
            "collision_links": [{"link": "chassis_link", "radius": 0.6}],
            "obstacles": []
        });
        let p: rgf_planner::Problem = serde_json::from_value(v).unwrap();
        let kin = ChainModel::from_urdf_str(DINOVA_URDF).unwrap();
        GraspNlp::new(&p, &kin).unwrap()
    }

    #[test]
    fn facing_theta_turns_the_grasp_to_the_robots_side() {
        let nlp = upright_far_side([0.0, std::f64::consts::PI]);
        assert!((nlp.z_g - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-9);
        let th = facing_theta(&nlp);
        // Independent check: the approach must point from the robot (−x) toward the object.
        let u = rotated_approach(&nlp, th);
        assert!(u.x > 0.99, "θ = {th}, approach {u}");
        // Within the interval only: with [0, 1] rad the best is the bound itself.
        let nlp = upright_far_side([0.0, 1.0]);
        let th = facing_theta(&nlp);
        assert!((th.abs() - 1.0).abs() < 0.09, "θ = {th}");
        assert!(th.cos() >= 1.0f64.cos() - 1e-9);
    }

    #[test]
    fn reach_posture_is_a_side_grasp() {
        let mut m = ChainModel::from_urdf_str(DINOVA_URDF).unwrap();
        let mut q = [0.0; NQ];
        q[3..].copy_from_slice(&ARM_REACH);
        m.update(&q);
        let f = m.frame_index("tool_frame").unwrap();
        let (mut p, mut j) = (Vector3::zeros(), rgf_planner::kin::Jac3::zeros());
        m.point(f, &mut p, &mut j);
        let r = m.rotation(f);
        assert!(
            (p - Vector3::new(REACH_XY[0], REACH_XY[1], 0.725)).norm() < 0.02,
            "{p}"
        );
        assert!(r.column(0).dot(&Vector3::z()) > 0.99);
        assert!(r.column(2).dot(&Vector3::x()) > 0.99);
    }
}

/// The receding-horizon driver's subgoals.
mod receding {
    use super::*;
    use nalgebra::Vector3;
    use rgf_planner::kin::{Jac3, Kinematics};
    use rgf_planner::receding::{CurrentConfig, GraspCandidate, PlannerConfig, RecedingPlanner};
    use std::time::Duration;

    const SEQ: &str = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../testdata/planner-set/dev/seq_00.json"
    );

    /// Drives a recorded sequence through the library API; every subgoal is FK(q_T) and
    /// later cycles are warm-started.
    #[test]
    fn follows_a_sequence() {
        let (probs, _) =
            rgf_planner::problem::parse_problems(&std::fs::read_to_string(SEQ).unwrap()).unwrap();
        let mut cfg = PlannerConfig::default();
        cfg.settings.time_budget = Duration::from_secs(2); // shared CI machines
        let mut planner = RecedingPlanner::dinova(cfg).unwrap();
        let mut check = ChainModel::from_urdf_str(DINOVA_URDF).unwrap();
        let ee = check.frame_index("tool_frame").unwrap();
        let mut warm = 0;
        for p in probs.iter().take(6) {
            let cand = GraspCandidate {
                position: p.grasp.position,
                orientation: p.grasp.orientation,
                approach: None,
            };
            let sub = planner
                .update(&CurrentConfig { q: p.q_start }, &cand, &p.obstacles)
                .unwrap();
            check.update(&sub.q_final);
            let (mut pe, mut j) = (Vector3::zeros(), Jac3::zeros());
            check.point(ee, &mut pe, &mut j);
            assert!((pe - sub.ee_position).norm() < 1e-9);
            assert!((pe - Vector3::from(p.grasp.position)).norm() < 1e-4);
            assert_eq!(sub.waypoints[0], p.q_start);
            warm += sub.warm_started as usize;
        }
        assert!(warm >= 4, "warm-started cycles: {warm}");
    }
}

/// Dev problems solved, verified by an independent recomputation of the max violation.
mod dev_problems {
    use super::*;
    use crate::common::{load, solver};
    use rgf_planner::Status;
    use rgf_testkit::planner_bench::independent_violation;

    #[test]
    fn feasible_singles_solve_to_the_best_known_objective() {
        let mut s = solver();
        let mut check = ChainModel::from_urdf_str(DINOVA_URDF).unwrap();
        // best-known objectives from the planner set's results/dev_multistart.tsv (for the
        // blocked single_006: the reference's cold objective; its best known is 0.295693)
        for (name, best) in [
            ("single_000.json", 0.326412),
            ("single_002.json", 0.274339),
            ("single_006.json", 0.353173),
        ] {
            let p = &load(name)[0];
            let sol = s.solve(p, None).unwrap();
            assert_eq!(sol.status, Status::Solved, "{name}");
            let mv = independent_violation(&mut check, p, &sol);
            assert!(mv <= 1e-6, "{name}: independent max violation {mv}");
            assert!(
                (mv - sol.max_violation).abs() < 1e-9,
                "{name}: reported {} vs {mv}",
                sol.max_violation
            );
            assert!(
                sol.objective <= best * 1.01,
                "{name}: objective {} vs best known {best}",
                sol.objective
            );
        }
    }
}
