//! The SQP subproblem on Clarabel, with its sparsity built once and values updated in place.
//!
//! Variables z = [d (nx); s (ns)], d the step, s ≥ 0 the elastic slacks of the linearized
//! constraints (one per collision row, one per position coordinate, one for the approach
//! interval, one for the alignment ball), ns = n_coll + 5:
//!
//! ```text
//! min ½ dᵀ(H + B)d + ∇fᵀd + μ·1ᵀs
//! s.t. g_i + ∇g_iᵀd + s_i ≥ 0                        (collision)
//!      |r_i + J_i d| ≤ tol + s_p,i                   (position)
//!      cos θ_max − s_a ≤ c + ∇cᵀd ≤ cos θ_min + s_a  (approach)
//!      ‖(x_ee − a_g) + J_x d‖ ≤ ρ + s_l              (alignment, second-order cone)
//!      s ≥ 0,  lb ≤ d ≤ ub                           (joint limits ∩ trust region)
//! ```
//! H is the exact cost Hessian kron(M, I₉); B holds one dense 9×9 block per waypoint (the
//! constraint-curvature approximation, see [`crate::sqp`]). Every QP is feasible (d = 0 with
//! large enough s), so Clarabel only fails on numerical trouble.

use crate::kin::NQ;
use crate::nlp::{GraspNlp, Linearization};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// Shape of a QP: everything its sparsity depends on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Shape {
    /// Waypoints N.
    pub n_wp: usize,
    /// Collision rows.
    pub n_coll: usize,
}

/// Outcome of one QP solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpStatus {
    /// Solved (or almost solved).
    Solved,
    /// Clarabel failed (numerics, iterations).
    Failed(SolverStatus),
}

/// The reusable QP workspace for one shape.
pub struct Qp {
    /// Its shape.
    pub shape: Shape,
    /// The Clarabel tuning it was built with.
    pub tuning: QpSettings,
    nx: usize,
    ns: usize,
    solver: DefaultSolver<f64>,
    p_vals: Vec<f64>,
    q: Vec<f64>,
    a_vals: Vec<f64>,
    b: Vec<f64>,
    /// nz positions of P entries: (block a, block b, joint i, joint j) for the band diagonals
    p_band: Vec<(usize, usize, usize)>,
    /// nz positions of the dense diagonal blocks, [t][i*9+j] (upper triangle i ≤ j only; others usize::MAX)
    p_block: Vec<[usize; 81]>,
    /// nz positions of the 9 d-entries of each nonlinear row (collision, pos±, app lo/hi, align 1..3)
    a_row: Vec<[usize; NQ]>,
    row_t: Vec<usize>,
    // row offsets
    r_pos: usize,
    r_app: usize,
    r_slack: usize,
    r_box: usize,
    r_soc: usize,
    /// QP iterations of the last solve.
    pub last_iterations: u32,
}

impl std::fmt::Debug for Qp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Qp")
            .field("shape", &self.shape)
            .finish_non_exhaustive()
    }
}

/// The tuning of Clarabel on the SQP subproblems (a field of
/// [`SqpSettings`](crate::sqp::SqpSettings)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpSettings {
    /// Interior-point iterations per QP.
    pub max_iter: u32,
    /// Absolute and relative duality-gap tolerance and the feasibility tolerance.
    pub tol: f64,
    /// Ruiz equilibration of the QP data.
    pub equilibrate: bool,
    /// Equilibration passes.
    pub equilibrate_max_iter: u32,
    /// Iterative refinement of the KKT solves.
    pub iterative_refinement: bool,
}

impl Default for QpSettings {
    fn default() -> Self {
        Self {
            max_iter: 60,
            tol: 1e-6,
            equilibrate: true,
            equilibrate_max_iter: 10,
            iterative_refinement: false,
        }
    }
}

/// Clarabel settings for the SQP subproblems: `s`, with presolve off and zeros kept so that
/// data updates are allowed.
pub fn settings(s: &QpSettings) -> Result<DefaultSettings<f64>, String> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(s.max_iter)
        .tol_gap_abs(s.tol)
        .tol_gap_rel(s.tol)
        .tol_feas(s.tol)
        .equilibrate_enable(s.equilibrate)
        .equilibrate_max_iter(s.equilibrate_max_iter)
        .iterative_refinement_enable(s.iterative_refinement)
        .build()
        .map_err(|e| format!("QP settings: {e}"))
}

struct Triplets {
    rows: Vec<usize>,
    cols: Vec<usize>,
}

impl Triplets {
    fn push(&mut self, r: usize, c: usize) -> usize {
        self.rows.push(r);
        self.cols.push(c);
        self.rows.len() - 1
    }
    /// CSC pattern (m×n) and the nz position of every triplet.
    fn build(&self, m: usize, n: usize) -> (CscMatrix<f64>, Vec<usize>) {
        let k = self.rows.len();
        let mut order: Vec<usize> = (0..k).collect();
        order.sort_by_key(|&i| (self.cols[i], self.rows[i]));
        let mut colptr = vec![0usize; n + 1];
        let mut rowval = Vec::with_capacity(k);
        let mut pos = vec![0usize; k];
        for (nz, &i) in order.iter().enumerate() {
            colptr[self.cols[i] + 1] += 1;
            rowval.push(self.rows[i]);
            pos[i] = nz;
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        for w in order.windows(2) {
            debug_assert!(
                (self.cols[w[0]], self.rows[w[0]]) != (self.cols[w[1]], self.rows[w[1]]),
                "duplicate entry"
            );
        }
        (CscMatrix::new(m, n, colptr, rowval, vec![0.0; k]), pos)
    }
}

impl Qp {
    /// Builds the sparsity for `nlp`'s shape and a Clarabel solver on it, tuned by `s`.
    pub fn new(nlp: &GraspNlp, s: &QpSettings) -> Result<Self, String> {
        let n_wp = nlp.n_wp;
        let nb = n_wp - 1;
        let nx = nlp.nx;
        let n_coll = nlp.n_coll();
        let ns = n_coll + 5;
        let nz = nx + ns;
        let s_coll = nx;
        let s_pos = nx + n_coll;
        let s_app = s_pos + 3;
        let s_al = s_app + 1;
        // ---- P (upper triangle)
        let mut pt = Triplets {
            rows: vec![],
            cols: vec![],
        };
        let mut p_block = vec![[usize::MAX; 81]; nb];
        let mut p_band = Vec::new();
        for a in 0..nb {
            for i in 0..NQ {
                for j in i..NQ {
                    p_block[a][i * NQ + j] = pt.push(NQ * a + i, NQ * a + j);
                }
            }
            for b in a + 1..nb {
                if nlp.m[a * nb + b] != 0.0 {
                    for i in 0..NQ {
                        p_band.push((a, b, pt.push(NQ * a + i, NQ * b + i)));
                    }
                }
            }
        }
        let (p_mat, p_pos) = pt.build(nz, nz);
        for blk in &mut p_block {
            for e in blk.iter_mut() {
                if *e != usize::MAX {
                    *e = p_pos[*e];
                }
            }
        }
        for e in &mut p_band {
            e.2 = p_pos[e.2];
        }
        // ---- A
        let mut at = Triplets {
            rows: vec![],
            cols: vec![],
        };
        let mut a_row: Vec<[usize; NQ]> = Vec::new();
        let mut row_t: Vec<usize> = Vec::new();
        let mut consts: Vec<(usize, f64)> = Vec::new();
        let mut nl_row = |at: &mut Triplets,
                          r: usize,
                          t: usize,
                          slack: Option<usize>,
                          consts: &mut Vec<(usize, f64)>| {
            let mut idx = [0; NQ];
            for (j, e) in idx.iter_mut().enumerate() {
                *e = at.push(r, NQ * (t - 1) + j);
            }
            if let Some(s) = slack {
                consts.push((at.push(r, s), -1.0));
            }
            a_row.push(idx);
            row_t.push(t);
        };
        let links = nlp.links().len();
        let nobs = nlp.obstacles.len();
        let mut r = 0;
        for t in 1..n_wp {
            for _ in 0..links * nobs {
                nl_row(&mut at, r, t, Some(s_coll + r), &mut consts);
                r += 1;
            }
        }
        let r_pos = r;
        for i in 0..3 {
            nl_row(&mut at, r, nb, Some(s_pos + i), &mut consts);
            nl_row(&mut at, r + 1, nb, Some(s_pos + i), &mut consts);
            r += 2;
        }
        let r_app = r;
        nl_row(&mut at, r, nb, Some(s_app), &mut consts);
        nl_row(&mut at, r + 1, nb, Some(s_app), &mut consts);
        r += 2;
        let r_slack = r;
        for k in 0..ns {
            consts.push((at.push(r, nx + k), -1.0));
            r += 1;
        }
        let r_box = r;
        for k in 0..nx {
            consts.push((at.push(r + k, k), 1.0));
            consts.push((at.push(r + nx + k, k), -1.0));
        }
        r += 2 * nx;
        let r_soc = r;
        consts.push((at.push(r, s_al), -1.0));
        for k in 0..3 {
            nl_row(&mut at, r + 1 + k, nb, None, &mut consts);
        }
        r += 4;
        let m = r;
        let (a_mat, a_pos) = at.build(m, nz);
        for row in &mut a_row {
            for e in row.iter_mut() {
                *e = a_pos[*e];
            }
        }
        let mut a_vals = vec![0.0; a_mat.nzval.len()];
        for &(k, v) in &consts {
            a_vals[a_pos[k]] = v;
        }
        let mut a_mat = a_mat;
        a_mat.nzval.copy_from_slice(&a_vals);
        // placeholder values so the setup sees a sensible matrix
        let mut p_mat = p_mat;
        let mut p_vals = vec![0.0; p_mat.nzval.len()];
        for blk in &p_block {
            for i in 0..NQ {
                p_vals[blk[i * NQ + i]] = 1.0;
            }
        }
        p_mat.nzval.copy_from_slice(&p_vals);
        let cones = [
            SupportedConeT::NonnegativeConeT(r_soc),
            SupportedConeT::SecondOrderConeT(4),
        ];
        let q = vec![0.0; nz];
        let mut b = vec![0.0; m];
        for v in &mut b[r_box..r_soc] {
            *v = 1.0;
        }
        b[r_soc] = 1.0;
        let solver = DefaultSolver::new(&p_mat, &q, &a_mat, &b, &cones, settings(s)?)
            .map_err(|e| e.to_string())?;
        Ok(Self {
            shape: Shape { n_wp, n_coll },
            tuning: *s,
            nx,
            ns,
            solver,
            p_vals,
            q,
            a_vals,
            b,
            p_band,
            p_block,
            a_row,
            row_t,
            r_pos,
            r_app,
            r_slack,
            r_box,
            r_soc,
            last_iterations: 0,
        })
    }

    /// Number of slack variables.
    pub fn n_slack(&self) -> usize {
        self.ns
    }

    /// Writes P = kron(M, I) + blockdiag(B_t) (B_t dense symmetric 9×9, row-major).
    pub fn set_hessian(&mut self, nlp: &GraspNlp, blocks: &[[f64; 81]]) {
        let nb = nlp.n_wp - 1;
        for (a, blk) in self.p_block.iter().enumerate() {
            for i in 0..NQ {
                for j in i..NQ {
                    let mut v = blocks[a][i * NQ + j];
                    if i == j {
                        v += nlp.m[a * nb + a];
                    }
                    self.p_vals[blk[i * NQ + j]] = v;
                }
            }
        }
        for &(a, b, k) in &self.p_band {
            self.p_vals[k] = nlp.m[a * nb + b];
        }
    }

    fn set_row(&mut self, row_idx: usize, r: usize, sign: f64, grad: &[f64; NQ], bval: f64) {
        for j in 0..NQ {
            self.a_vals[self.a_row[row_idx][j]] = sign * grad[j];
        }
        self.b[r] = bval;
    }

    /// Writes the linearization at the current iterate, the step bounds and the penalty μ.
    pub fn set_linearization(
        &mut self,
        nlp: &GraspNlp,
        lin: &Linearization,
        lb: &[f64],
        ub: &[f64],
        mu: f64,
    ) {
        let nx = self.nx;
        self.q[..nx].copy_from_slice(&lin.grad);
        for v in &mut self.q[nx..] {
            *v = mu;
        }
        let mut k = 0;
        for (r, row) in lin.coll.iter().enumerate() {
            self.set_row(k, r, -1.0, &row.grad, row.val);
            k += 1;
        }
        let tol = nlp.pos_tol;
        for i in 0..3 {
            let row = &lin.pos[i];
            self.set_row(k, self.r_pos + 2 * i, 1.0, &row.grad, tol - row.val);
            self.set_row(
                k + 1,
                self.r_pos + 2 * i + 1,
                -1.0,
                &row.grad,
                tol + row.val,
            );
            k += 2;
        }
        let ap = &lin.approach;
        self.set_row(k, self.r_app, -1.0, &ap.grad, ap.val - nlp.cos_lo);
        let relax = if nlp.has_upper { 0.0 } else { 2.0 };
        self.set_row(
            k + 1,
            self.r_app + 1,
            1.0,
            &ap.grad,
            nlp.cos_hi - ap.val + relax,
        );
        k += 2;
        for i in 0..self.ns {
            self.b[self.r_slack + i] = 0.0;
        }
        for i in 0..nx {
            self.b[self.r_box + i] = ub[i];
            self.b[self.r_box + nx + i] = -lb[i];
        }
        self.b[self.r_soc] = nlp.rho;
        for i in 0..3 {
            let mut g = [0.0; NQ];
            for (j, gj) in g.iter_mut().enumerate() {
                *gj = lin.align_j[(i, j)];
            }
            self.set_row(k + i, self.r_soc + 1 + i, -1.0, &g, lin.align_v[i]);
        }
    }

    /// Solves; on success `d` and `s` hold the step and slacks.
    pub fn solve(&mut self, d: &mut [f64], s: &mut [f64]) -> QpStatus {
        // the data were checked at construction; updates with the same pattern cannot fail
        let ok = self.solver.update_P(&self.p_vals).is_ok()
            && self.solver.update_A(&self.a_vals).is_ok()
            && self.solver.update_q(&self.q).is_ok()
            && self.solver.update_b(&self.b).is_ok();
        if !ok {
            return QpStatus::Failed(SolverStatus::NumericalError);
        }
        self.solver.solve();
        let sol = &self.solver.solution;
        self.last_iterations = sol.iterations;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                d.copy_from_slice(&sol.x[..self.nx]);
                for (o, v) in s.iter_mut().zip(&sol.x[self.nx..]) {
                    *o = v.max(0.0);
                }
                QpStatus::Solved
            }
            st => QpStatus::Failed(st),
        }
    }

    /// Duals of the nonlinear rows after a solve: `y[j]` for the d-gradient of the Lagrangian,
    /// i.e. adds Σ_rows z_row · a_row(lin) into `out` (nx), where a_row are the d-parts of A.
    pub fn constraint_gradient(&self, lin: &Linearization, nlp: &GraspNlp, out: &mut [f64]) {
        let z = &self.solver.solution.z;
        out.iter_mut().for_each(|v| *v = 0.0);
        let mut add = |k: usize, zr: f64, sign: f64, g: &[f64; NQ]| {
            let t = self.row_t[k];
            for j in 0..NQ {
                out[NQ * (t - 1) + j] += zr * sign * g[j];
            }
        };
        let mut k = 0;
        for (r, row) in lin.coll.iter().enumerate() {
            add(k, z[r], -1.0, &row.grad);
            k += 1;
        }
        for i in 0..3 {
            add(k, z[self.r_pos + 2 * i], 1.0, &lin.pos[i].grad);
            add(k + 1, z[self.r_pos + 2 * i + 1], -1.0, &lin.pos[i].grad);
            k += 2;
        }
        add(k, z[self.r_app], -1.0, &lin.approach.grad);
        add(k + 1, z[self.r_app + 1], 1.0, &lin.approach.grad);
        k += 2;
        for i in 0..3 {
            let mut g = [0.0; NQ];
            for (j, gj) in g.iter_mut().enumerate() {
                *gj = lin.align_j[(i, j)];
            }
            add(k + i, z[self.r_soc + 1 + i], -1.0, &g);
        }
        let _ = nlp;
    }

    /// Whether a solve has completed (its duals are valid).
    pub fn has_solution(&self) -> bool {
        self.solver.solution.status == SolverStatus::Solved
            || self.solver.solution.status == SolverStatus::AlmostSolved
    }

    /// Multipliers of the nonlinear rows in the last solution.
    pub fn multipliers(&self) -> crate::nlp::Multipliers<'_> {
        let z = &self.solver.solution.z;
        let p = self.r_pos;
        crate::nlp::Multipliers {
            coll: &z[..self.r_pos],
            pos: [(z[p], z[p + 1]), (z[p + 2], z[p + 3]), (z[p + 4], z[p + 5])],
            approach: (z[self.r_app], z[self.r_app + 1]),
            align: [z[self.r_soc + 1], z[self.r_soc + 2], z[self.r_soc + 3]],
        }
    }

    /// Largest multiplier of a nonlinear constraint in the last solution.
    pub fn max_multiplier(&self) -> f64 {
        let z = &self.solver.solution.z;
        let mut m = z[..self.r_slack].iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let soc = &z[self.r_soc..self.r_soc + 4];
        m = m.max(soc[0].abs());
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every field of [`QpSettings`] reaches Clarabel's settings.
    #[test]
    fn settings_reach_clarabel() {
        let s = QpSettings {
            max_iter: 7,
            tol: 3e-5,
            equilibrate: false,
            equilibrate_max_iter: 4,
            iterative_refinement: true,
        };
        let d = settings(&s).unwrap();
        assert_eq!(d.max_iter, 7);
        assert_eq!(
            (d.tol_gap_abs, d.tol_gap_rel, d.tol_feas),
            (3e-5, 3e-5, 3e-5)
        );
        assert!(!d.equilibrate_enable);
        assert_eq!(d.equilibrate_max_iter, 4);
        assert!(d.iterative_refinement_enable);
        let d = settings(&QpSettings::default()).unwrap();
        assert_eq!(d.max_iter, 60);
        assert!(d.equilibrate_enable && !d.iterative_refinement_enable);
    }
}
