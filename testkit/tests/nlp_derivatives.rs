//! The grasp NLP's derivatives (`rgf_planner::nlp`): objective and constraint rows and the
//! constraint Hessian against central finite differences, and the convexified blocks, on
//! the independent [`ChainModel`] (until rgf-testkit: `rgf_planner::nlp`'s unit tests).

// As in rgf-planner: the checks index several arrays in lockstep; range loops are clearer.
#![allow(clippy::needless_range_loop)]

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rgf_planner::kin::{DINOVA_URDF, NQ};
use rgf_planner::nlp::{Convexification, GraspNlp, Linearization, Multipliers, Row};
use rgf_planner::Problem;
use rgf_testkit::chain::ChainModel;

fn problem() -> Problem {
    let v = serde_json::json!({
        "format": "rgf-grasp-problem/1", "waypoints": 5,
        "q_start": [0.1, -0.2, 0.3, 0.2, -0.3, 0.9, 0.4, -0.5, 0.2],
        "grasp": {"position": [1.2, 0.3, 0.72], "orientation": [0.1, 0.7, 0.05, 0.7],
                  "align_axis": "x", "approach_axis": "z", "angle": [0.2, 1.5]},
        "collision_links": [{"link": "chassis_link", "radius": 0.6}, {"link": "upper_wrist_link", "radius": 0.2}],
        "obstacles": [{"center": [1.5, 0.9, 0.3], "radius": 0.7}, {"center": [0.5, -0.4, 0.8], "radius": 0.2}]
    });
    serde_json::from_value(v).unwrap()
}

/// Objective and constraint rows vs central finite differences, at random points.
#[test]
fn derivatives_match_finite_differences() {
    let mut kin = ChainModel::from_urdf_str(DINOVA_URDF).unwrap();
    let nlp = GraspNlp::new(&problem(), &kin).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut lin = nlp.alloc_lin();
    let mut lp = nlp.alloc_lin();
    let mut lm = nlp.alloc_lin();
    for _ in 0..5 {
        let x: Vec<f64> = (0..nlp.nx).map(|_| rng.random_range(-1.5..1.5)).collect();
        nlp.linearize(&mut kin, &x, &mut lin);
        let h = 1e-6;
        for i in 0..nlp.nx {
            let (t, j) = (i / NQ + 1, i % NQ);
            let mut xp = x.clone();
            xp[i] += h;
            let mut xm = x.clone();
            xm[i] -= h;
            nlp.linearize(&mut kin, &xp, &mut lp);
            nlp.linearize(&mut kin, &xm, &mut lm);
            let fd = (lp.f - lm.f) / (2.0 * h);
            assert!(
                (fd - lin.grad[i]).abs() < 1e-6 * (1.0 + fd.abs()),
                "grad {i}"
            );
            let check = |a: &Row, b: &Row, c: &Row, what: &str| {
                let fd = (b.val - c.val) / (2.0 * h);
                let an = if a.t == t { a.grad[j] } else { 0.0 };
                assert!(
                    (fd - an).abs() < 1e-6,
                    "{what} d/dx{i}: fd {fd} analytic {an}"
                );
            };
            for r in 0..lin.coll.len() {
                check(&lin.coll[r], &lp.coll[r], &lm.coll[r], "collision");
            }
            for r in 0..3 {
                check(&lin.pos[r], &lp.pos[r], &lm.pos[r], "position");
            }
            check(&lin.approach, &lp.approach, &lm.approach, "approach");
            let fdv = (lp.align_v - lm.align_v) / (2.0 * h);
            let an = if t == nlp.n_wp - 1 {
                lin.align_j.column(j).into_owned()
            } else {
                Vector3::zeros()
            };
            assert!((fdv - an).norm() < 1e-6, "align");
        }
        // constraint Hessian vs finite differences of the multiplier-weighted gradient
        let zc: Vec<f64> = (0..lin.coll.len())
            .map(|_| rng.random_range(0.0..2.0))
            .collect();
        let z = Multipliers {
            coll: &zc,
            pos: [(0.3, 1.1), (0.7, 0.0), (0.0, 2.0)],
            approach: (0.4, 0.9),
            align: [0.5, -0.8, 0.3],
        };
        let lag_grad = |l: &Linearization| -> Vec<f64> {
            let mut g = vec![0.0; nlp.nx];
            let mut add = |t: usize, s: f64, gr: &[f64; NQ]| {
                for j in 0..NQ {
                    g[NQ * (t - 1) + j] += s * gr[j];
                }
            };
            for (r, row) in l.coll.iter().enumerate() {
                add(row.t, -z.coll[r], &row.grad);
            }
            for i in 0..3 {
                add(l.pos[i].t, z.pos[i].0 - z.pos[i].1, &l.pos[i].grad);
            }
            add(l.approach.t, z.approach.1 - z.approach.0, &l.approach.grad);
            for i in 0..3 {
                let mut gr = [0.0; NQ];
                for j in 0..NQ {
                    gr[j] = l.align_j[(i, j)];
                }
                add(l.approach.t, -z.align[i], &gr);
            }
            g
        };
        let mut blocks = vec![[0.0; 81]; nlp.n_wp - 1];
        nlp.constraint_hessian(&lin, &z, None, &mut blocks);
        for i in 0..nlp.nx {
            let mut xp = x.clone();
            xp[i] += h;
            let mut xm = x.clone();
            xm[i] -= h;
            nlp.linearize(&mut kin, &xp, &mut lp);
            nlp.linearize(&mut kin, &xm, &mut lm);
            let (gp, gm) = (lag_grad(&lp), lag_grad(&lm));
            for k in 0..nlp.nx {
                let fd = (gp[k] - gm[k]) / (2.0 * h);
                let an = if i / NQ == k / NQ {
                    blocks[i / NQ][(i % NQ) * NQ + k % NQ]
                } else {
                    0.0
                };
                assert!(
                    (fd - an).abs() < 1e-5 * (1.0 + fd.abs()),
                    "hessian ({i},{k}): fd {fd} analytic {an}"
                );
            }
        }
        // Hessian of the cost: gradient differences are exact
        let mut xp = x.clone();
        xp[3] += 0.5;
        nlp.linearize(&mut kin, &xp, &mut lp);
        let n1 = nlp.n_wp - 1;
        for i in 0..nlp.nx {
            let (a, ja) = (i / NQ, i % NQ);
            let hv = if ja == 3 { nlp.m[a * n1] * 0.5 } else { 0.0 };
            assert!((lp.grad[i] - lin.grad[i] - hv).abs() < 1e-9);
        }
    }
}
/// The projected blocks follow the convexification they are given: with every
/// multiplier zero the constraint curvature is zero, so the last block is exactly
/// σ·min(1, cap)·(J_posᵀJ_pos + J_alignᵀJ_align) (PSD: the projection keeps it) and the
/// others are zero; without convexification (or σ = 0) every block is zero.
#[test]
fn projected_blocks_follow_the_convexification() {
    let mut kin = ChainModel::from_urdf_str(DINOVA_URDF).unwrap();
    let nlp = GraspNlp::new(&problem(), &kin).unwrap();
    let x: Vec<f64> = (0..nlp.nx).map(|i| 0.1 * (i % 7) as f64 - 0.3).collect();
    let mut lin = nlp.alloc_lin();
    nlp.linearize(&mut kin, &x, &mut lin);
    let zc = vec![0.0; lin.coll.len()];
    let z = Multipliers {
        coll: &zc,
        pos: [(0.0, 0.0); 3],
        approach: (0.0, 0.0),
        align: [0.0; 3],
    };
    let s = lin.ee_j.transpose() * lin.ee_j + lin.align_j.transpose() * lin.align_j;
    let nb = nlp.n_wp - 1;
    let mut blocks = vec![[0.0; 81]; nb];
    let cases = [
        (None, 0.0),
        (Some(Convexification::default()), 3.0),
        (
            Some(Convexification {
                sigma: 2.0,
                cap: 0.5,
                collision_rows: true,
            }),
            1.0,
        ),
        (
            Some(Convexification {
                sigma: 0.0,
                ..Convexification::default()
            }),
            0.0,
        ),
    ];
    for (cvx, scale) in cases {
        nlp.constraint_hessian(&lin, &z, cvx.as_ref(), &mut blocks);
        for (t, blk) in blocks.iter().enumerate() {
            for i in 0..NQ {
                for k in 0..NQ {
                    let want = if t == nb - 1 { scale * s[(i, k)] } else { 0.0 };
                    let got = blk[i * NQ + k];
                    assert!(
                        (got - want).abs() <= 1e-9 * (1.0 + want.abs()),
                        "{cvx:?}: block {t} ({i},{k}) {got} vs {want}"
                    );
                }
            }
        }
    }
}
