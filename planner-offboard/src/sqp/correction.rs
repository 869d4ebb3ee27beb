//! The cheap second-order correction (a least-norm projection onto the active constraints)
//! and the linearization copies it works on.

use crate::kin::NQ;
use crate::nlp::{GraspNlp, Linearization, Row};

/// Most active rows the cheap second-order correction handles (else it is skipped).
pub(super) const MAX_ACTIVE: usize = 24;

/// Cheap second-order correction: the least-norm step δ = −Gᵀ(GGᵀ)⁻¹c that moves the
/// constraints active in the last QP (and those violated at the trial) back onto their
/// boundaries, with G their Jacobian at x and c their values at the trial x + d. Writes
/// x + d + δ (clamped to the limits) into `xt`. Returns false when it does not apply.
pub(super) fn projection_correction(
    nlp: &GraspNlp,
    lin: &Linearization,
    lt: &Linearization,
    z: &crate::nlp::Multipliers,
    x: &[f64],
    d: &[f64],
    xt: &mut [f64],
) -> bool {
    let mut rows = [Row::default(); MAX_ACTIVE];
    let mut k = 0;
    let zmax = z.coll.iter().fold(0.0f64, |a, v| a.max(v.abs())).max(1.0);
    let thr = 1e-7 * zmax;
    let mut push = |t: usize, g: &[f64; NQ], res: f64| -> bool {
        if k == MAX_ACTIVE {
            return false;
        }
        rows[k] = Row {
            t,
            val: res,
            grad: *g,
        };
        k += 1;
        true
    };
    let tn = nlp.n_wp - 1;
    for i in 0..3 {
        let r = lt.pos[i].val;
        let active = z.pos[i].0.abs() + z.pos[i].1.abs() > thr;
        if (active || r.abs() > nlp.pos_tol)
            && !push(tn, &lin.pos[i].grad, r - r.clamp(-nlp.pos_tol, nlp.pos_tol))
        {
            return false;
        }
    }
    let va = lt.align_v.norm();
    let za = z.align[0].abs() + z.align[1].abs() + z.align[2].abs();
    if (za > thr || va > nlp.rho) && va > 1e-12 {
        let u = lt.align_v / va;
        let g = lin.align_j.tr_mul(&u);
        let mut gr = [0.0; NQ];
        gr.copy_from_slice(g.as_slice());
        if !push(tn, &gr, va - nlp.rho) {
            return false;
        }
    }
    let c = lt.approach.val;
    if (z.approach.0 > thr || c < nlp.cos_lo) && !push(tn, &lin.approach.grad, c - nlp.cos_lo) {
        return false;
    }
    if nlp.has_upper
        && (z.approach.1 > thr || c > nlp.cos_hi)
        && !push(tn, &lin.approach.grad, c - nlp.cos_hi)
    {
        return false;
    }
    for (r, row) in lin.coll.iter().enumerate() {
        let g = lt.coll[r].val;
        if (z.coll[r] > thr || g < 0.0) && !push(row.t, &row.grad, g) {
            return false;
        }
    }
    if k == 0 {
        return false;
    }
    // K = G Gᵀ (+ tiny regularization), Cholesky, y = K⁻¹ c
    let mut m = [[0.0f64; MAX_ACTIVE]; MAX_ACTIVE];
    for a in 0..k {
        for b in 0..=a {
            let v = if rows[a].t == rows[b].t {
                (0..NQ).map(|j| rows[a].grad[j] * rows[b].grad[j]).sum()
            } else {
                0.0
            };
            m[a][b] = v;
        }
        m[a][a] += 1e-10;
    }
    for a in 0..k {
        for b in 0..a {
            let mut s = m[a][b];
            for c in 0..b {
                s -= m[a][c] * m[b][c];
            }
            m[a][b] = s / m[b][b];
        }
        let mut s = m[a][a];
        for c in 0..a {
            s -= m[a][c] * m[a][c];
        }
        if s <= 1e-14 {
            return false;
        }
        m[a][a] = s.sqrt();
    }
    let mut y = [0.0f64; MAX_ACTIVE];
    for a in 0..k {
        let mut s = rows[a].val;
        for c in 0..a {
            s -= m[a][c] * y[c];
        }
        y[a] = s / m[a][a];
    }
    for a in (0..k).rev() {
        let mut s = y[a];
        for c in a + 1..k {
            s -= m[c][a] * y[c];
        }
        y[a] = s / m[a][a];
    }
    for i in 0..nlp.nx {
        xt[i] = x[i] + d[i];
    }
    for a in 0..k {
        let o = NQ * (rows[a].t - 1);
        for j in 0..NQ {
            xt[o + j] -= rows[a].grad[j] * y[a];
        }
    }
    for i in 0..nlp.nx {
        let j = i % NQ;
        xt[i] = xt[i].clamp(nlp.lower[j], nlp.upper[j]);
    }
    true
}

/// `dst` = `src` without allocating (the derived `clone_from` would reallocate).
pub(super) fn copy_linearization(src: &Linearization, dst: &mut Linearization) {
    dst.f = src.f;
    dst.grad.copy_from_slice(&src.grad);
    dst.coll.copy_from_slice(&src.coll);
    dst.pos = src.pos;
    dst.approach = src.approach;
    dst.align_v = src.align_v;
    dst.align_j = src.align_j;
    dst.ee_p = src.ee_p;
    dst.ee_r = src.ee_r;
    dst.link_j.copy_from_slice(&src.link_j);
    dst.link_w.copy_from_slice(&src.link_w);
    dst.coll_u.copy_from_slice(&src.coll_u);
    dst.ee_j = src.ee_j;
    dst.ee_w = src.ee_w;
    dst.approach_j = src.approach_j;
}

/// `lc` = `lin` with constraint values c(x + d) − ∇c(x)·d (values of `lt` at the trial).
pub(super) fn shifted_linearization(
    lin: &Linearization,
    lt: &Linearization,
    d: &[f64],
    lc: &mut Linearization,
) {
    copy_linearization(lin, lc);
    let dot = |row: &crate::nlp::Row| -> f64 {
        (0..NQ).map(|j| row.grad[j] * d[NQ * (row.t - 1) + j]).sum()
    };
    for (c, t) in lc.coll.iter_mut().zip(&lt.coll) {
        c.val = t.val - dot(c);
    }
    for (c, t) in lc.pos.iter_mut().zip(&lt.pos) {
        c.val = t.val - dot(c);
    }
    lc.approach.val = lt.approach.val - dot(&lc.approach);
    let tn = lc.approach.t;
    let dt = nalgebra::SVector::<f64, NQ>::from_column_slice(&d[NQ * (tn - 1)..NQ * tn]);
    lc.align_v = lt.align_v - lin.align_j * dt;
}
