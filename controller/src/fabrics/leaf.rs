//! Scalar and 3-D leaf expressions: barrier (collision, limits) and attractor terms, each as
//! the pair (metric M, force f = M·h) of its weighted geometry plus the energy force f_e of
//! its Lagrangian, all in the leaf's task space.

use super::params::{Attractor, Barrier};
use nalgebra::Vector3;

/// A leaf evaluated in a 1-D task space.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Scalar {
    /// Metric M = ∂²L/∂ẋ².
    pub m: f64,
    /// Geometry force f = M·h (spec M ẍ + f = 0).
    pub f: f64,
    /// Energy force f_e = (∂²L/∂ẋ∂x) ẋ − ∂L/∂x.
    pub fe: f64,
}

/// ½(1 − sign ẋ) with sign(0) = 0: 1 approaching, 0 receding, ½ at rest.
#[inline]
pub fn gate(xd: f64) -> f64 {
    if xd < 0.0 {
        1.0
    } else if xd > 0.0 {
        0.0
    } else {
        0.5
    }
}

/// Support window w(x) = (1 − x/x_max)² and its derivative; (1, 0) when unbounded.
#[inline]
fn window(x: f64, support: f64) -> (f64, f64) {
    if support == f64::INFINITY {
        (1.0, 0.0)
    } else if x >= support {
        (0.0, 0.0)
    } else {
        let inv = 1.0 / support;
        let t = 1.0 - x * inv;
        (t * t, -2.0 * t * inv)
    }
}

/// x^p for the small integer powers of the leaf expressions (multiplications, no libm).
#[inline]
pub fn ipow(x: f64, p: i32) -> f64 {
    match p {
        0 => 1.0,
        1 => x,
        2 => x * x,
        3 => x * x * x,
        4 => {
            let y = x * x;
            y * y
        }
        5 => {
            let y = x * x;
            y * y * x
        }
        6 => {
            let y = x * x * x;
            y * y
        }
        _ => x.powi(p),
    }
}

/// Evaluates a barrier leaf at (x, ẋ). Energy L = k(x)·gate·ẋ² with k = k_e x^(−p_e) w(x),
/// so M = 2k·gate and f_e = k'(x)·gate·ẋ²; geometry h = −k_g x^(−p_g)·gate_g·ẋ², f = M h.
#[inline]
pub fn barrier(b: &Barrier, x: f64, xd: f64) -> Scalar {
    let (w, dw) = window(x, b.support);
    if w == 0.0 {
        return Scalar::default();
    }
    let inv_x = 1.0 / x;
    let ge = if b.energy_gated { gate(xd) } else { 1.0 };
    let xe = ipow(inv_x, b.energy_power);
    let k = b.energy_gain * xe * w;
    let dk = b.energy_gain * (-(b.energy_power as f64) * xe * inv_x * w + xe * dw);
    let m = 2.0 * k * ge;
    let gg = if b.geometry_gated { gate(xd) } else { 1.0 };
    let h = -b.geometry_gain * ipow(inv_x, b.geometry_power) * gg * xd * xd;
    Scalar {
        m,
        f: m * h,
        fe: dk * ge * xd * xd,
    }
}

/// An attractor evaluated at task error x (3-D): metric M = `m`·I and force f = M ∇ψ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Attract {
    /// Scalar metric (M = m I = 2G).
    pub m: f64,
    /// ∇ψ.
    pub grad: Vector3<f64>,
}

/// Evaluates an attractor with potential weight `weight` at error `x`.
#[inline]
pub fn attractor(a: &Attractor, weight: f64, x: &Vector3<f64>) -> Attract {
    let r = x.norm();
    let g = (a.metric_high - a.metric_low) * (-(a.metric_width * r).powi(2)).exp() + a.metric_low;
    let grad = if r > 0.0 {
        x * (weight * a.gain * (a.sharpness * r).tanh() / r)
    } else {
        Vector3::zeros()
    };
    Attract { m: 2.0 * g, grad }
}

/// The attractor potential ψ itself (for energy checks and tests).
pub fn attractor_potential(a: &Attractor, weight: f64, x: &Vector3<f64>) -> f64 {
    let r = x.norm();
    let s = a.sharpness;
    // log(1 + exp(−2 s r)) computed without overflow.
    weight * a.gain * (r + (-2.0 * s * r).exp().ln_1p() / s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fabrics::params::FabricParams;

    /// L(x, ẋ) of a barrier, written independently from the closed forms above.
    fn lagrangian(b: &Barrier, x: f64, xd: f64) -> f64 {
        let w = if b.support.is_finite() {
            (1.0 - x / b.support).max(0.0).powi(2)
        } else {
            1.0
        };
        let ge = if b.energy_gated {
            0.5 * (1.0 - xd.signum() * (xd != 0.0) as i32 as f64)
        } else {
            1.0
        };
        b.energy_gain / x.powi(b.energy_power) * w * ge * xd * xd
    }

    #[test]
    fn barrier_energy_matches_euler_lagrange_by_finite_differences() {
        for params in [FabricParams::reference(), FabricParams::default()] {
            for b in [params.collision, params.limit, params.self_collision] {
                for &(x, xd) in &[(0.3, -0.7), (0.05, -1.3), (1.7, 0.4), (0.2, 0.9)] {
                    let e = barrier(&b, x, xd);
                    let h = 1e-5;
                    let l = |x: f64, xd: f64| lagrangian(&b, x, xd);
                    // M = ∂²L/∂ẋ² (L is quadratic in ẋ on each side of 0).
                    let m_fd = (l(x, xd + h) - 2.0 * l(x, xd) + l(x, xd - h)) / (h * h);
                    // f_e = ∂²L/∂ẋ∂x · ẋ − ∂L/∂x.
                    let dl_dxd = |x: f64| (l(x, xd + h) - l(x, xd - h)) / (2.0 * h);
                    let mixed = (dl_dxd(x + h) - dl_dxd(x - h)) / (2.0 * h);
                    let dl_dx = (l(x + h, xd) - l(x - h, xd)) / (2.0 * h);
                    let fe_fd = mixed * xd - dl_dx;
                    let tol = |v: f64| 1e-4 * v.abs().max(1e-3);
                    assert!((e.m - m_fd).abs() < tol(m_fd), "M {} vs {m_fd}", e.m);
                    assert!((e.fe - fe_fd).abs() < tol(fe_fd), "fe {} vs {fe_fd}", e.fe);
                }
            }
        }
    }

    #[test]
    fn reference_collision_geometry_as_written() {
        // h = -0.5 / x^5 * gate * ẋ², L = 0.1/x ẋ² → M = 0.2/x.
        let b = FabricParams::reference().collision;
        let (x, xd) = (0.4_f64, -0.8_f64);
        let e = barrier(&b, x, xd);
        assert!((e.m - 0.2 / x).abs() < 1e-15);
        let h = -0.5 / x.powi(5) * xd * xd;
        assert!((e.f - e.m * h).abs() < 1e-12);
        assert_eq!(barrier(&b, x, 0.8).f, 0.0);
    }

    #[test]
    fn finite_support_is_exactly_zero_outside() {
        let b = FabricParams::default().collision;
        assert_eq!(barrier(&b, b.support, -1.0), Scalar::default());
        assert_eq!(barrier(&b, b.support * 2.0, -1.0), Scalar::default());
        assert!(barrier(&b, b.support * 0.99, -1.0).m > 0.0);
    }

    #[test]
    fn attractor_gradient_matches_potential() {
        let a = FabricParams::reference().attractor;
        for x in [
            Vector3::new(0.3, -0.2, 0.5),
            Vector3::new(0.01, 0.002, -0.004),
        ] {
            let g = attractor(&a, 3.0, &x).grad;
            let h = 1e-6;
            for i in 0..3 {
                let mut dx = Vector3::zeros();
                dx[i] = h;
                let fd = (attractor_potential(&a, 3.0, &(x + dx))
                    - attractor_potential(&a, 3.0, &(x - dx)))
                    / (2.0 * h);
                assert!(
                    (g[i] - fd).abs() < 1e-6 * fd.abs().max(1.0),
                    "{} vs {fd}",
                    g[i]
                );
            }
        }
        assert_eq!(attractor(&a, 1.0, &Vector3::zeros()).grad, Vector3::zeros());
    }
}
