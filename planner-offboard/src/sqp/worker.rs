//! One worker's SQP: its buffers and QP workspaces, its share of the θ multi-start, and one
//! start's trust-region iterations ([`Worker::run_start`]).

use super::correction::{projection_correction, shifted_linearization};
use super::curvature::{damped_bfgs, hess_mul};
use super::starts::{better, rank, Shared, StartOutcome};
use super::{trace, HessianMode, SqpSettings};
use crate::guess;
use crate::kin::{Kinematics, NQ};
use crate::nlp::{GraspNlp, Linearization, NlpError};
use crate::problem::Status;
use crate::qp::{Qp, QpSettings, QpStatus};
use std::sync::atomic::Ordering;
use std::time::Instant;

/// Reusable buffers (sized on first use for a shape; no allocation afterwards).
#[derive(Debug, Default)]
pub(super) struct Buffers {
    pub(super) x: Vec<f64>,
    pub(super) xt: Vec<f64>,
    pub(super) best_x: Vec<f64>,
    pub(super) keep_x: Vec<f64>,
    pub(super) d: Vec<f64>,
    pub(super) s: Vec<f64>,
    pub(super) lb: Vec<f64>,
    pub(super) ub: Vec<f64>,
    pub(super) pd: Vec<f64>,
    pub(super) gc_old: Vec<f64>,
    pub(super) gc_new: Vec<f64>,
    pub(super) blocks: Vec<[f64; 81]>,
}

pub(super) fn resize(v: &mut Vec<f64>, n: usize) {
    v.clear();
    v.resize(n, 0.0);
}

/// One thread's workspace: a kinematic model, QP workspaces per shape, buffers, counters.
#[derive(Debug)]
pub(super) struct Worker<K: Kinematics> {
    pub(super) kin: K,
    pub(super) qps: Vec<Qp>,
    pub(super) buf: Buffers,
    pub(super) lin: Option<(Linearization, Linearization, Linearization)>,
    pub(super) qp_iters: u32,
    pub(super) qp_solves: u32,
    pub(super) iter_allocs: u64,
    pub(super) qp_allocs: u64,
    /// Best start of the last multi-start on this worker: outcome, θ (x in `buf.keep_x`).
    pub(super) best: Option<(StartOutcome, Option<f64>)>,
    pub(super) iterations: u32,
    pub(super) starts: u32,
}

impl<K: Kinematics> Worker<K> {
    pub(super) fn new(kin: K) -> Self {
        Self {
            kin,
            qps: Vec::new(),
            buf: Buffers::default(),
            lin: None,
            qp_iters: 0,
            qp_solves: 0,
            iter_allocs: 0,
            qp_allocs: 0,
            best: None,
            iterations: 0,
            starts: 0,
        }
    }

    /// Sizes the buffers and finds (or builds) the QP for this shape; resets the counters.
    pub(super) fn begin(&mut self, nlp: &GraspNlp, qs: &QpSettings) -> Result<usize, NlpError> {
        self.reset();
        self.prepare(nlp);
        self.qp_index(nlp, qs)
    }

    /// Clears the per-solve counters and the best start.
    pub(super) fn reset(&mut self) {
        self.qp_iters = 0;
        self.qp_solves = 0;
        self.iter_allocs = 0;
        self.qp_allocs = 0;
        self.best = None;
        self.iterations = 0;
        self.starts = 0;
    }

    /// Keeps `o` (x in `buf.best_x`) if it ranks better than this worker's best.
    pub(super) fn keep(&mut self, o: StartOutcome, th: Option<f64>) {
        if self.best.is_none_or(|(b, _)| rank(&o) < rank(&b)) {
            self.best = Some((o, th));
            self.buf.keep_x.copy_from_slice(&self.buf.best_x);
        }
    }

    /// Runs θ starts taken from the shared queue until done, budget, or enough solved.
    pub(super) fn multistart(
        &mut self,
        st: &SqpSettings,
        nlp: &GraspNlp,
        qi: usize,
        deadline: Instant,
        sh: &Shared,
    ) {
        // Start 0 is the grasp from the robot's own side; then the fixed rotations,
        // skipping those within 0.3 rad of it.
        let facing = guess::facing_theta(nlp);
        loop {
            if Instant::now() >= deadline || sh.done(st, None) {
                break;
            }
            let k = sh.next.fetch_add(1, Ordering::Relaxed);
            if k > st.thetas.len() {
                break;
            }
            let th = if k == 0 { facing } else { st.thetas[k - 1] };
            if k > 0 && (th - facing).abs() < 0.3 {
                sh.skip(k);
                continue;
            }
            let qt = guess::final_config(nlp, th);
            guess::straight_line(nlp, &qt, &mut self.buf.x);
            let o = self.run_start(st, nlp, qi, st.delta0, st.mu0, deadline, Some((sh, k)));
            self.iterations += o.iterations;
            self.starts += 1;
            sh.record(k, &o);
            self.keep(o, Some(th));
        }
    }

    pub(super) fn qp_index(&mut self, nlp: &GraspNlp, qs: &QpSettings) -> Result<usize, NlpError> {
        let shape = crate::qp::Shape {
            n_wp: nlp.n_wp,
            n_coll: nlp.n_coll(),
        };
        if let Some(i) = self
            .qps
            .iter()
            .position(|q| q.shape == shape && q.tuning == *qs)
        {
            return Ok(i);
        }
        let qp = Qp::new(nlp, qs).map_err(NlpError::Qp)?;
        self.qps.push(qp);
        Ok(self.qps.len() - 1)
    }

    pub(super) fn prepare(&mut self, nlp: &GraspNlp) {
        let n = nlp.nx;
        let b = &mut self.buf;
        if b.x.len() != n {
            for v in [
                &mut b.x,
                &mut b.xt,
                &mut b.best_x,
                &mut b.keep_x,
                &mut b.d,
                &mut b.lb,
                &mut b.ub,
                &mut b.pd,
                &mut b.gc_old,
                &mut b.gc_new,
            ] {
                resize(v, n);
            }
            b.blocks = vec![[0.0; 81]; nlp.n_wp - 1];
        }
        resize(&mut b.s, nlp.n_coll() + 5);
        let fresh = match &self.lin {
            Some((l, _, _)) => l.coll.len() != nlp.n_coll() || l.grad.len() != n,
            None => true,
        };
        if fresh {
            self.lin = Some((nlp.alloc_lin(), nlp.alloc_lin(), nlp.alloc_lin()));
        }
    }

    /// One SQP run from `buf.x`; the best point found is left in `buf.best_x`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn run_start(
        &mut self,
        st: &SqpSettings,
        nlp: &GraspNlp,
        qi: usize,
        delta0: f64,
        mu0: f64,
        deadline: Instant,
        multistart: Option<(&Shared, usize)>,
    ) -> StartOutcome {
        let warm = multistart.is_none();
        let b = &mut self.buf;
        let (lin, lt, lc) = self.lin.as_mut().expect("prepared");
        let qp = &mut self.qps[qi];
        let n = nlp.nx;
        let nb = nlp.n_wp - 1;
        for i in 0..n {
            let j = i % NQ;
            b.x[i] = b.x[i].clamp(nlp.lower[j], nlp.upper[j]);
        }
        nlp.linearize(&mut self.kin, &b.x, lin);
        if warm && st.hessian == HessianMode::ExactProjected && qp.has_solution() {
            // warm: the constraint curvature at the new point with the previous cycle's
            // final multipliers (same QP workspace, so its duals are still there)
            nlp.constraint_hessian(
                lin,
                &qp.multipliers(),
                Some(&st.convexification),
                &mut b.blocks,
            );
        } else {
            for blk in &mut b.blocks {
                blk.fill(0.0);
            }
        }
        let mut v1 = nlp.l1_violation(lin);
        let mut mv = nlp.max_violation(&b.x, lin).0;
        let mut mu = mu0;
        let mut delta = delta0;
        let mut status = Status::MaxIterations;
        let mut best = (mv, lin.f);
        b.best_x.copy_from_slice(&b.x);
        let mut it = 0;
        let mut fails = 0;
        // ℓ1 violation when the penalty first reached its largest value, and the iteration
        let mut stall_ref: Option<(f64, u32)> = None;
        // the last accepted step: iteration and ∞-norm (superlinear-convergence test)
        let mut prev_step: Option<(u32, f64)> = None;
        let alloc0 = crate::alloc_count::count();
        let mut qp_alloc = 0;
        while it < st.max_iter {
            if Instant::now() >= deadline {
                break;
            }
            // another worker's starts already settled the multi-start: this start is one
            // the sequential order would not have run
            if multistart.is_some_and(|(sh, k)| sh.done(st, Some(k))) {
                break;
            }
            it += 1;
            for i in 0..n {
                let j = i % NQ;
                b.lb[i] = (nlp.lower[j] - b.x[i]).max(-delta);
                b.ub[i] = (nlp.upper[j] - b.x[i]).min(delta);
            }
            qp.set_hessian(nlp, &b.blocks);
            qp.set_linearization(nlp, lin, &b.lb, &b.ub, mu);
            let tq = Instant::now();
            let a0 = crate::alloc_count::count();
            let qs = qp.solve(&mut b.d, &mut b.s);
            qp_alloc += crate::alloc_count::count() - a0;
            self.qp_solves += 1;
            let tq = tq.elapsed();
            self.qp_iters += qp.last_iterations;
            if qs != QpStatus::Solved {
                fails += 1;
                delta *= 0.25;
                if fails > 4 || delta < 1e-10 {
                    if mv > 1e-3 && mu >= st.mu_max {
                        status = Status::Infeasible;
                    }
                    break;
                }
                continue;
            }
            // predicted reduction of the merit by the QP model
            let mut quad = 0.0;
            hess_mul(nlp, &b.blocks, &b.d, &mut b.pd);
            for i in 0..n {
                quad += b.d[i] * (lin.grad[i] + 0.5 * b.pd[i]);
            }
            let ssum: f64 = b.s.iter().sum();
            let pred = mu * v1 - (quad + mu * ssum);
            let dnorm = b.d.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let feasible = mv <= st.feas_tol;
            if st.stall_iters > 0 && mu >= st.mu_max && mv > 1e-3 {
                match stall_ref {
                    None => stall_ref = Some((v1, it)),
                    Some((v0, i0)) if it >= i0 + st.stall_iters => {
                        if v1 > 0.99 * v0 && ssum > 0.99 * v1 {
                            status = Status::Infeasible;
                            break;
                        }
                        stall_ref = Some((v1, it));
                    }
                    Some(_) => {}
                }
            } else {
                stall_ref = None;
            }
            if pred <= st.opt_tol * (1.0 + lin.f.abs() + mu * v1) || dnorm < 1e-10 {
                if feasible {
                    status = Status::Solved;
                    break;
                }
                if mu >= st.mu_max || ssum >= v1 * (1.0 - 1e-9) {
                    // no linearized progress on the violation is possible: locally infeasible
                    status = Status::Infeasible;
                    break;
                }
                mu = (mu * 10.0).min(st.mu_max);
                continue;
            }
            // penalty: keep μ above the multipliers
            let lam = qp.max_multiplier();
            let raise = lam > 0.9 * mu && ssum > 1e-10;
            // trial point
            for i in 0..n {
                let j = i % NQ;
                b.xt[i] = (b.x[i] + b.d[i]).clamp(nlp.lower[j], nlp.upper[j]);
            }
            nlp.linearize(&mut self.kin, &b.xt, lt);
            let mut v1t = nlp.l1_violation(lt);
            let ared = (lin.f + mu * v1) - (lt.f + mu * v1t);
            let mut ratio = ared / pred;
            let ratio_plain = ratio;
            let delta_qp = delta;
            if trace() {
                eprintln!(
                    "it {it:3} f {:.6} mv {mv:.2e} v1 {v1:.2e} pred {pred:.2e} ratio {ratio:.3} |d| {dnorm:.2e} delta {delta:.2e} mu {mu:.0e} ssum {ssum:.1e} lam {lam:.1e} qpit {} qp_us {}",
                    lin.f, qp.last_iterations, tq.as_micros()
                );
            }
            if ratio <= 1e-4
                && st.second_order_correction
                && projection_correction(nlp, lin, lt, &qp.multipliers(), &b.x, &b.d, &mut b.xt)
            {
                // cheap second-order correction first (no QP)
                nlp.linearize(&mut self.kin, &b.xt, lc);
                let v = nlp.l1_violation(lc);
                let a2 = (lin.f + mu * v1) - (lc.f + mu * v);
                if trace() {
                    eprintln!("    projection ratio {:.3}", a2 / pred);
                }
                if a2 / pred > 1e-4 {
                    for i in 0..n {
                        b.d[i] = b.xt[i] - b.x[i];
                    }
                    ratio = a2 / pred;
                    v1t = v;
                    std::mem::swap(lt, lc);
                }
            }
            if ratio <= 1e-4 && st.second_order_correction && v1 <= st.soc_max_violation {
                // second-order correction (Maratos effect): same model, constraint values
                // shifted to c(x + d) − ∇c(x)·d
                shifted_linearization(lin, lt, &b.d, lc);
                qp.set_linearization(nlp, lc, &b.lb, &b.ub, mu);
                let a0 = crate::alloc_count::count();
                let qs2 = qp.solve(&mut b.pd, &mut b.s);
                qp_alloc += crate::alloc_count::count() - a0;
                self.qp_solves += 1;
                if qs2 == QpStatus::Solved {
                    self.qp_iters += qp.last_iterations;
                    for i in 0..n {
                        let j = i % NQ;
                        b.xt[i] = (b.x[i] + b.pd[i]).clamp(nlp.lower[j], nlp.upper[j]);
                    }
                    nlp.linearize(&mut self.kin, &b.xt, lt);
                    let v = nlp.l1_violation(lt);
                    let a2 = (lin.f + mu * v1) - (lt.f + mu * v);
                    if a2 / pred > 1e-4 {
                        for i in 0..n {
                            b.d[i] = b.xt[i] - b.x[i];
                        }
                        ratio = a2 / pred;
                        v1t = v;
                    }
                    if trace() {
                        eprintln!("    soc ratio {:.3}", a2 / pred);
                    }
                }
            }
            if ratio > 1e-4 {
                if st.hessian == HessianMode::BlockBfgs {
                    // y = ∇ₓ(zᵀc)(x⁺) − ∇ₓ(zᵀc)(x), blockwise, with the latest multipliers
                    qp.constraint_gradient(lin, nlp, &mut b.gc_old);
                    qp.constraint_gradient(lt, nlp, &mut b.gc_new);
                    for (t, blk) in b.blocks.iter_mut().enumerate() {
                        let r = NQ * t..NQ * (t + 1);
                        damped_bfgs(blk, &b.d[r.clone()], &b.gc_old[r.clone()], &b.gc_new[r]);
                    }
                }
                if st.hessian == HessianMode::ExactProjected {
                    nlp.constraint_hessian(
                        lt,
                        &qp.multipliers(),
                        Some(&st.convexification),
                        &mut b.blocks,
                    );
                }
                std::mem::swap(&mut b.x, &mut b.xt);
                std::mem::swap(lin, lt);
                v1 = v1t;
                mv = nlp.max_violation(&b.x, lin).0;
                if ratio > 0.5 && dnorm > 0.8 * delta {
                    delta = (2.0 * delta).min(st.delta_max);
                } else if ratio < 0.25 {
                    delta = 0.5 * dnorm;
                }
                if better(mv, lin.f, best, st.feas_tol) {
                    best = (mv, lin.f);
                    b.best_x.copy_from_slice(&b.x);
                }
                // converged after the step: feasible, and the step's predicted merit decrease
                // was already below the (looser) stationarity tolerance
                if mv <= st.feas_tol && pred <= st.opt_tol_step * (1.0 + lin.f.abs()) {
                    status = Status::Solved;
                    break;
                }
                // converged by superlinear contraction: two consecutive plain steps strictly
                // inside the trust region, the model exact on the last one, and the step norm
                // contracting by ≥ 10×, so the next step's decrease ≈ pred·(|d_k|/|d_{k−1}|)²
                // is below the stationarity tolerance; the point itself is feasible (checked)
                if st.superlinear_stop && mv <= st.feas_tol {
                    if let Some((pi, pn)) = prev_step {
                        let c = dnorm / pn;
                        if pi + 1 == it
                            && c <= 0.1
                            && dnorm < 0.5 * delta_qp
                            && (0.8..=1.2).contains(&ratio_plain)
                            && pred * c * c <= st.opt_tol_step * (1.0 + lin.f.abs())
                        {
                            status = Status::Solved;
                            break;
                        }
                    }
                }
                prev_step = Some((it, dnorm));
            } else {
                delta = st.shrink * dnorm;
                if delta < 1e-9 {
                    status = if mv <= st.feas_tol {
                        Status::MaxIterations
                    } else {
                        Status::Infeasible
                    };
                    break;
                }
            }
            if raise {
                mu = (mu * 10.0).min(st.mu_max);
            }
        }
        let _ = nb;
        self.iter_allocs += crate::alloc_count::count() - alloc0;
        self.qp_allocs += qp_alloc;
        if status == Status::Solved {
            b.best_x.copy_from_slice(&b.x);
            best = (mv, lin.f);
        }
        StartOutcome {
            status,
            f: best.1,
            viol: best.0,
            iterations: it,
            mu,
        }
    }
}
