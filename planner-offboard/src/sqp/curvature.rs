//! The QP Hessian's pieces: the product with kron(M, I) + blockdiag(B), and the damped BFGS
//! update of one constraint-curvature block.

use crate::kin::NQ;
use crate::nlp::GraspNlp;

/// out = (kron(M, I) + blockdiag(B)) d.
pub(super) fn hess_mul(nlp: &GraspNlp, blocks: &[[f64; 81]], d: &[f64], out: &mut [f64]) {
    let nb = nlp.n_wp - 1;
    for a in 0..nb {
        for i in 0..NQ {
            let mut v = 0.0;
            for c in 0..nb {
                v += nlp.m[a * nb + c] * d[NQ * c + i];
            }
            for j in 0..NQ {
                v += blocks[a][i * NQ + j] * d[NQ * a + j];
            }
            out[NQ * a + i] = v;
        }
    }
}

/// Powell-damped BFGS update of a symmetric PSD block B (row-major 9×9) with step s and
/// gradient difference y = g_new − g_old; starts from B = 0 with a scaled identity.
pub(super) fn damped_bfgs(bm: &mut [f64; 81], s: &[f64], g_old: &[f64], g_new: &[f64]) {
    let mut y = [0.0; NQ];
    for i in 0..NQ {
        y[i] = g_new[i] - g_old[i];
    }
    let ss: f64 = s.iter().map(|v| v * v).sum();
    if ss < 1e-16 {
        return;
    }
    let mut sy: f64 = (0..NQ).map(|i| s[i] * y[i]).sum();
    let mut bs = [0.0; NQ];
    let mut sbs = 0.0;
    for i in 0..NQ {
        for j in 0..NQ {
            bs[i] += bm[i * NQ + j] * s[j];
        }
        sbs += s[i] * bs[i];
    }
    if sbs < 1e-12 * ss {
        // empty block: start from the scaled identity γI with γ = yᵀy / sᵀy (if curvature is positive)
        let yy: f64 = y.iter().map(|v| v * v).sum();
        if sy <= 1e-12 * ss {
            return;
        }
        let g = (yy / sy).min(1e4);
        for i in 0..NQ {
            bm[i * NQ + i] = g;
            bs[i] = g * s[i];
        }
        sbs = g * ss;
    }
    // Powell damping: θ so that sᵀr ≥ 0.2 sᵀBs
    let th = if sy < 0.2 * sbs {
        0.8 * sbs / (sbs - sy)
    } else {
        1.0
    };
    let mut r = [0.0; NQ];
    for i in 0..NQ {
        r[i] = th * y[i] + (1.0 - th) * bs[i];
    }
    sy = (0..NQ).map(|i| s[i] * r[i]).sum();
    for i in 0..NQ {
        for j in 0..NQ {
            bm[i * NQ + j] += r[i] * r[j] / sy - bs[i] * bs[j] / sbs;
        }
    }
}
