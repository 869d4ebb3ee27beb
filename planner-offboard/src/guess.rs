//! Initial guesses: a base-placement heuristic for the final waypoint and straight-line
//! interpolation from q_start, for a given rotation θ of the approach direction.

use crate::kin::{Config, NQ};
use crate::nlp::GraspNlp;
use nalgebra::Vector3;

/// An arm posture (joint_1..joint_6) that, with the base at the origin facing +x, puts the
/// tool at (`REACH_XY`, 0.725) with tool x = world z and tool z = world +x: the side-grasp
/// reaching posture (the same data the shared reference solver uses; see the test
/// `guess::reach_posture_is_a_side_grasp` in rgf-testkit's `tests/planner_oracle.rs` for its
/// check against independent kinematics).
pub const ARM_REACH: [f64; 6] = [0.2787, -0.0301, 0.9368, 1.0967, 0.6581, 0.381];
/// Tool position of [`ARM_REACH`] in the base frame (x, y).
pub const REACH_XY: [f64; 2] = [0.6, 0.1];

fn wrap(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    (a + std::f64::consts::PI).rem_euclid(tau) - std::f64::consts::PI
}

/// Approach direction z_g rotated by θ about the align axis a_g.
pub fn rotated_approach(nlp: &GraspNlp, theta: f64) -> Vector3<f64> {
    let (a, z) = (nlp.a_g, nlp.z_g);
    let (s, c) = theta.sin_cos();
    z * c + a.cross(&z) * s + a * a.dot(&z) * (1.0 - c)
}

/// The approach rotation θ (about a_g, within the problem's interval on cos θ) whose
/// approach direction points most nearly from the robot's base toward the grasp point in
/// the horizontal plane: the grasp from the robot's own side, the natural first start when
/// the interval is wide (an upright object graspable from any side). Searched on a 5° grid.
pub fn facing_theta(nlp: &GraspNlp) -> f64 {
    let (dx, dy) = (nlp.pg.x - nlp.q0[0], nlp.pg.y - nlp.q0[1]);
    let n = dx.hypot(dy);
    if n < 1e-6 {
        return 0.0;
    }
    let want = Vector3::new(dx / n, dy / n, 0.0);
    let mut best = (f64::NEG_INFINITY, 0.0);
    for k in -36..=36 {
        let th = f64::from(k) * std::f64::consts::PI / 36.0;
        let c = th.cos();
        if c < nlp.cos_lo - 1e-9 || c > nlp.cos_hi + 1e-9 {
            continue;
        }
        let score = rotated_approach(nlp, th).dot(&want);
        if score > best.0 {
            best = (score, th);
        }
    }
    best.1
}

/// Final configuration: base placed so that the reaching posture's tool lands on the grasp
/// point approaching along the (θ-rotated) approach direction; yaw unwrapped near q_start's.
pub fn final_config(nlp: &GraspNlp, theta: f64) -> Config {
    let u = rotated_approach(nlp, theta);
    let q0 = nlp.q0;
    let mut h = [u.x, u.y];
    let nh = (h[0] * h[0] + h[1] * h[1]).sqrt();
    if nh < 1e-6 {
        h = [nlp.pg.x - q0[0], nlp.pg.y - q0[1]];
    }
    let yaw = h[1].atan2(h[0]);
    let yaw = q0[2] + wrap(yaw - q0[2]);
    let (s, c) = yaw.sin_cos();
    let mut q = [0.0; NQ];
    q[0] = nlp.pg.x - (c * REACH_XY[0] - s * REACH_XY[1]);
    q[1] = nlp.pg.y - (s * REACH_XY[0] + c * REACH_XY[1]);
    q[2] = yaw;
    q[3..].copy_from_slice(&ARM_REACH);
    for j in 0..NQ {
        q[j] = q[j].clamp(nlp.lower[j], nlp.upper[j]);
    }
    q
}

/// Straight line q_start → `qt` as x = [q_1..q_{N−1}], written into `x`.
pub fn straight_line(nlp: &GraspNlp, qt: &Config, x: &mut [f64]) {
    let n = nlp.n_wp;
    for t in 1..n {
        let a = t as f64 / (n - 1) as f64;
        for j in 0..NQ {
            x[NQ * (t - 1) + j] = nlp.q0[j] + (qt[j] - nlp.q0[j]) * a;
        }
    }
}
