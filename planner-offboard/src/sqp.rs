//! The SQP: trust-region Sℓ1QP on Clarabel with multi-start over the approach angle θ.
//!
//! Each iteration solves the elastic QP of [`crate::qp`] with the exact (constant) cost
//! Hessian plus an optional damped-BFGS approximation of the constraint curvature per
//! waypoint block, inside an ∞-norm trust region intersected with the joint limits (so every
//! iterate satisfies the limits exactly). Steps are accepted on the ℓ1 merit
//! φ = f + μ·v₁ by the ratio of actual to predicted reduction; μ grows when the QP's
//! multipliers reach it. Converged when feasible (max violation ≤ `feas_tol`) and the QP
//! predicts no merit decrease (stationarity of the penalty function, relative `opt_tol`).
//! Infeasible when the iterate is a stationary point of the violation at the largest μ.

use crate::guess;
use crate::kin::{Config, Kinematics, NQ};
use crate::nlp::{Constraint, Convexification, GraspNlp, Linearization, NlpError, Row};
use crate::problem::{Problem, Status};
use crate::qp::{Qp, QpSettings, QpStatus};
use nalgebra::{Matrix3, Vector3};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// Constraint-curvature model in the QP Hessian.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HessianMode {
    /// Exact cost Hessian only (constraint curvature ignored).
    CostOnly,
    /// Exact cost Hessian + damped BFGS of the constraint part, one 9×9 block per waypoint.
    BlockBfgs,
    /// Exact cost Hessian + the exact constraint part of the Lagrangian Hessian (analytic
    /// second derivatives, multipliers of the last QP), each 9×9 block projected to PSD.
    ExactProjected,
}

/// SQP settings.
#[derive(Debug, Clone)]
pub struct SqpSettings {
    /// Iterations per start.
    pub max_iter: u32,
    /// Wall-time budget of one solve (all starts).
    pub time_budget: Duration,
    /// Feasibility tolerance on the max violation (solution units).
    pub feas_tol: f64,
    /// Relative stationarity tolerance on the predicted merit decrease.
    pub opt_tol: f64,
    /// Stationarity tolerance checked right after an accepted step (saves the confirming QP).
    pub opt_tol_step: f64,
    /// Initial trust radius (cold).
    pub delta0: f64,
    /// Initial trust radius (warm).
    pub delta_warm: f64,
    /// Largest trust radius.
    pub delta_max: f64,
    /// Initial penalty.
    pub mu0: f64,
    /// Largest penalty (reaching it while stationary and infeasible means infeasible).
    pub mu_max: f64,
    /// Hessian model.
    pub hessian: HessianMode,
    /// Approach rotations θ tried, in order, on a cold start.
    pub thetas: Vec<f64>,
    /// Threads for the cold multi-start (1: sequential).
    pub threads: usize,
    /// Cold: stop trying further θ once this many starts solved.
    pub enough_solved: usize,
    /// Cold: also stop once two solved starts agree, their objectives within this relative
    /// difference (0: off).
    pub agree_tol: f64,
    /// Try a second-order correction before rejecting a step.
    pub second_order_correction: bool,
    /// Cold: give up after this many starts ended locally infeasible (nothing feasible found).
    pub infeasible_starts: usize,
    /// Trust radius after a rejected step, as a fraction of the step's ∞-norm.
    pub shrink: f64,
    /// QP second-order correction only when the ℓ1 violation is at most this (far from
    /// feasible, the Maratos effect is not what rejects steps).
    pub soc_max_violation: f64,
    /// Stop on superlinear contraction of accepted steps (saves the confirming QP).
    pub superlinear_stop: bool,
    /// Locally infeasible when, at the largest penalty and far from feasible (max violation
    /// above 1e-3), the ℓ1 violation fell by less than 1 % over this many iterations and the
    /// QP cannot remove 1 % of it either (0: off).
    pub stall_iters: u32,
    /// Convexification of the exact constraint Hessian's blocks (`ExactProjected`).
    pub convexification: Convexification,
    /// Clarabel's tuning on the subproblems.
    pub qp: QpSettings,
}

impl Default for SqpSettings {
    fn default() -> Self {
        Self {
            max_iter: 50,
            time_budget: Duration::from_millis(100),
            feas_tol: 1e-7,
            opt_tol: 1e-7,
            opt_tol_step: 1e-6,
            delta0: 1.0,
            delta_warm: 0.3,
            delta_max: 4.0,
            mu0: 5.0,
            mu_max: 1e4,
            hessian: HessianMode::ExactProjected,
            // the two symmetric rotations first: with two solved starts this found the best
            // known objective (±1 %) on 93 of the 95 feasible dev singles, as often as
            // {0, ±0.6} with three solved starts did
            thetas: vec![0.6, -0.6, 0.0, 1.0, -1.0, 1.4, -1.4],
            enough_solved: 2,
            agree_tol: 0.0,
            threads: 2,
            second_order_correction: true,
            shrink: 0.5,
            infeasible_starts: 2,
            stall_iters: 2,
            superlinear_stop: true,
            soc_max_violation: f64::INFINITY,
            convexification: Convexification::default(),
            qp: QpSettings::default(),
        }
    }
}

/// Warm-start data carried across a receding sequence.
#[derive(Debug, Clone)]
pub struct WarmStart {
    /// Previous waypoints q_0..q_{N−1}.
    pub q: Vec<Config>,
    /// Penalty at the end of the previous solve.
    pub mu: f64,
}

/// A solve's answer.
#[derive(Debug, Clone)]
pub struct Solution {
    /// Outcome.
    pub status: Status,
    /// Waypoints q_0..q_{N−1}.
    pub q: Vec<Config>,
    /// Cost.
    pub objective: f64,
    /// Max violation recomputed at `q`.
    pub max_violation: f64,
    /// The constraint attaining it.
    pub worst: Constraint,
    /// SQP iterations, all starts.
    pub iterations: u32,
    /// Clarabel iterations, all QPs.
    pub qp_iterations: u32,
    /// QPs solved (Clarabel calls).
    pub qp_solves: u32,
    /// Starts run.
    pub starts: u32,
    /// θ of the start that produced the answer (None: warm start).
    pub theta: Option<f64>,
    /// Wall time of the solve.
    pub solve_time: Duration,
    /// End-effector position FK(q_{N−1}).
    pub ee_position: Vector3<f64>,
    /// End-effector rotation FK(q_{N−1}).
    pub ee_rotation: Matrix3<f64>,
    /// Data to warm-start the next solve.
    pub warm: WarmStart,
    /// Allocations counted inside the SQP iterations of this solve (needs
    /// [`crate::alloc_count::CountingAlloc`] as the global allocator; else 0).
    pub iteration_allocations: u64,
    /// Of those, inside Clarabel's `solve` and data updates.
    pub qp_allocations: u64,
}

/// Reusable buffers (sized on first use for a shape; no allocation afterwards).
#[derive(Debug, Default)]
struct Buffers {
    x: Vec<f64>,
    xt: Vec<f64>,
    best_x: Vec<f64>,
    keep_x: Vec<f64>,
    d: Vec<f64>,
    s: Vec<f64>,
    lb: Vec<f64>,
    ub: Vec<f64>,
    pd: Vec<f64>,
    gc_old: Vec<f64>,
    gc_new: Vec<f64>,
    blocks: Vec<[f64; 81]>,
}

fn resize(v: &mut Vec<f64>, n: usize) {
    v.clear();
    v.resize(n, 0.0);
}

/// Result of one start.
#[derive(Debug, Clone, Copy)]
struct StartOutcome {
    status: Status,
    f: f64,
    viol: f64,
    iterations: u32,
    mu: f64,
}

/// One thread's workspace: a kinematic model, QP workspaces per shape, buffers, counters.
#[derive(Debug)]
struct Worker<K: Kinematics> {
    kin: K,
    qps: Vec<Qp>,
    buf: Buffers,
    lin: Option<(Linearization, Linearization, Linearization)>,
    qp_iters: u32,
    qp_solves: u32,
    iter_allocs: u64,
    qp_allocs: u64,
    /// Best start of the last multi-start on this worker: outcome, θ (x in `buf.keep_x`).
    best: Option<(StartOutcome, Option<f64>)>,
    iterations: u32,
    starts: u32,
}

/// Counters shared by the multi-start workers.
#[derive(Debug, Default)]
struct Shared {
    next: AtomicUsize,
    solved: AtomicUsize,
    infeasible: AtomicUsize,
    feasible_seen: AtomicBool,
    /// Finished starts by index in `thetas`.
    finished: std::sync::Mutex<[Option<Finished>; MAX_STARTS]>,
}

/// Most θ starts the multi-start tracks.
const MAX_STARTS: usize = 16;

/// How a start ended, for the multi-start's stopping rule.
#[derive(Debug, Clone, Copy)]
struct Finished {
    solved: bool,
    infeasible: bool,
    feasible: bool,
    f: f64,
}

impl Shared {
    fn record(&self, k: usize, o: &StartOutcome) {
        let fin = Finished {
            solved: o.status == Status::Solved,
            infeasible: o.status == Status::Infeasible
                || (o.status != Status::Solved && o.viol > 1e-3),
            feasible: rank(o).0 < 2,
            f: o.f,
        };
        if fin.solved {
            self.solved.fetch_add(1, Ordering::Relaxed);
        }
        if fin.feasible {
            self.feasible_seen.store(true, Ordering::Relaxed);
        }
        if fin.infeasible {
            self.infeasible.fetch_add(1, Ordering::Relaxed);
        }
        if k < MAX_STARTS {
            self.finished.lock().unwrap_or_else(|e| e.into_inner())[k] = Some(fin);
        }
    }

    /// Marks start `k` as skipped (a duplicate of the facing start), so the prefix rule
    /// of [`Self::done`] passes over it.
    fn skip(&self, k: usize) {
        if k < MAX_STARTS {
            self.finished.lock().unwrap_or_else(|e| e.into_inner())[k] = Some(Finished {
                solved: false,
                infeasible: false,
                feasible: false,
                f: f64::INFINITY,
            });
        }
    }

    /// Whether the multi-start is settled for a start of index `k` (None: any new start),
    /// with the outcome the sequential order would give: some prefix 0..=i of the starts has
    /// finished, i < k, with enough of them solved (or two solved agreeing), or enough of
    /// them ended at infeasible stationary points with none feasible (the scene is then
    /// taken as infeasible). So a running start is abandoned only when the sequential order
    /// would not have run it, whatever the threads' timing.
    fn done(&self, st: &SqpSettings, k: Option<usize>) -> bool {
        let fin = self.finished.lock().unwrap_or_else(|e| e.into_inner());
        let (mut solved, mut infeasible, mut feasible) = (0, 0, false);
        let mut fs = [0.0f64; MAX_STARTS];
        for (i, o) in fin.iter().enumerate() {
            let Some(o) = o else { return false };
            if k.is_some_and(|k| i >= k) {
                return false;
            }
            if o.solved {
                if st.agree_tol > 0.0
                    && fs[..solved]
                        .iter()
                        .any(|f| (f - o.f).abs() <= st.agree_tol * f.abs().max(o.f.abs()))
                {
                    return true;
                }
                fs[solved] = o.f;
                solved += 1;
            }
            infeasible += usize::from(o.infeasible);
            feasible |= o.feasible;
            if solved >= st.enough_solved || (infeasible >= st.infeasible_starts && !feasible) {
                return true;
            }
        }
        false
    }
}

/// The planner's solver: settings and one workspace per thread (multi-start in parallel).
#[derive(Debug)]
pub struct Solver<K: Kinematics> {
    /// Settings.
    pub settings: SqpSettings,
    main: Worker<K>,
    helpers: Vec<Worker<K>>,
}

impl<K: Kinematics + Clone + Send> Solver<K> {
    /// A solver on a kinematic model.
    pub fn new(kin: K, settings: SqpSettings) -> Self {
        // the trace switch's environment look-up allocates on first use: here, not in the
        // iterations
        let _ = trace();
        let helpers = (1..settings.threads.max(1))
            .map(|_| Worker::new(kin.clone()))
            .collect();
        Self {
            settings,
            main: Worker::new(kin),
            helpers,
        }
    }

    /// The kinematic model.
    pub fn kinematics(&mut self) -> &mut K {
        &mut self.main.kin
    }

    /// Solves `problem`, warm-started from `warm` if given (falling back to the θ multi-start
    /// when the warm start does not solve).
    pub fn solve(
        &mut self,
        problem: &Problem,
        warm: Option<&WarmStart>,
    ) -> Result<Solution, NlpError> {
        let t0 = Instant::now();
        let st = &self.settings;
        if st.time_budget.is_zero() {
            return Err(NlpError::Settings(
                "time budget is 0 ms: no start could run (solver.time_budget_ms, --planner-budget-ms)"
                    .into(),
            ));
        }
        if st.max_iter == 0 {
            return Err(NlpError::Settings(
                "max_iter is 0: no iteration could run (solver.max_iter, --planner-max-iter)"
                    .into(),
            ));
        }
        let nlp = GraspNlp::new(problem, &self.main.kin)?;
        let deadline = t0 + st.time_budget;
        let main = &mut self.main;
        let qi = main.begin(&nlp, &st.qp)?;
        for h in &mut self.helpers {
            h.reset();
        }
        let mut warm_best: Option<StartOutcome> = None;
        if let Some(w) = warm.filter(|w| w.q.len() == nlp.n_wp) {
            for t in 1..nlp.n_wp {
                main.buf.x[NQ * (t - 1)..NQ * t].copy_from_slice(&w.q[t]);
            }
            let mu = w.mu.clamp(st.mu0, st.mu_max);
            let o = main.run_start(st, &nlp, qi, st.delta_warm, mu, deadline, None);
            main.iterations += o.iterations;
            main.starts += 1;
            main.keep(o, None);
            warm_best = Some(o);
        }
        let shared = Shared::default();
        if warm_best.is_none_or(|b| b.status != Status::Solved) {
            let mut qis = Vec::with_capacity(self.helpers.len());
            for h in &mut self.helpers {
                qis.push(h.begin(&nlp, &st.qp)?);
            }
            if self.helpers.is_empty() {
                main.multistart(st, &nlp, qi, deadline, &shared);
            } else {
                std::thread::scope(|sc| {
                    let nlp = &nlp;
                    let shared = &shared;
                    for (h, &hq) in self.helpers.iter_mut().zip(&qis) {
                        sc.spawn(move || h.multistart(st, nlp, hq, deadline, shared));
                    }
                    main.multistart(st, nlp, qi, deadline, shared);
                });
            }
        }
        // the best over all workers
        let mut wi: Option<usize> = None; // None: main, Some(i): helper i
        let mut best = main.best;
        for (i, h) in self.helpers.iter().enumerate() {
            if let Some(hb) = h.best {
                if best.is_none_or(|b| rank(&hb.0) < rank(&b.0)) {
                    best = Some(hb);
                    wi = Some(i);
                }
            }
        }
        let Some((mut o, theta)) = best else {
            return Err(NlpError::Settings(format!(
                "no start ran within the time budget of {} ms",
                st.time_budget.as_millis()
            )));
        };
        let infeasible = shared.infeasible.load(Ordering::Relaxed);
        if rank(&o).0 == 2 && infeasible >= st.infeasible_starts {
            // nothing feasible from any start, and the starts ended at (numerically) stationary
            // points of the violation: report infeasible with the most violated constraint
            o.status = Status::Infeasible;
        }
        let mut iterations = main.iterations;
        let mut starts = main.starts;
        let (mut qp_iters, mut qp_solves, mut ia, mut qa) = (
            main.qp_iters,
            main.qp_solves,
            main.iter_allocs,
            main.qp_allocs,
        );
        for h in &self.helpers {
            iterations += h.iterations;
            starts += h.starts;
            qp_iters += h.qp_iters;
            qp_solves += h.qp_solves;
            ia += h.iter_allocs;
            qa += h.qp_allocs;
        }
        if let Some(i) = wi {
            let src = &self.helpers[i].buf.keep_x;
            main.buf.keep_x.copy_from_slice(src);
        }
        // final evaluation at the answer, recomputed from q
        let best_q = &main.buf.keep_x;
        let (lin, _, _) = main.lin.as_mut().expect("prepared");
        nlp.linearize(&mut main.kin, best_q, lin);
        let (mv, worst) = nlp.max_violation(best_q, lin);
        let status = match o.status {
            Status::Solved if mv <= st.feas_tol.max(1e-6) => Status::Solved,
            Status::Solved => Status::MaxIterations,
            s => s,
        };
        let q = nlp.waypoints(best_q);
        Ok(Solution {
            status,
            objective: lin.f,
            max_violation: mv,
            worst,
            iterations,
            qp_iterations: qp_iters,
            qp_solves,
            starts,
            theta,
            solve_time: t0.elapsed(),
            ee_position: lin.ee_p,
            ee_rotation: lin.ee_r,
            warm: WarmStart {
                q: q.clone(),
                mu: o.mu,
            },
            q,
            iteration_allocations: ia,
            qp_allocations: qa,
        })
    }
}

impl<K: Kinematics> Worker<K> {
    fn new(kin: K) -> Self {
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
    fn begin(&mut self, nlp: &GraspNlp, qs: &QpSettings) -> Result<usize, NlpError> {
        self.reset();
        self.prepare(nlp);
        self.qp_index(nlp, qs)
    }

    /// Clears the per-solve counters and the best start.
    fn reset(&mut self) {
        self.qp_iters = 0;
        self.qp_solves = 0;
        self.iter_allocs = 0;
        self.qp_allocs = 0;
        self.best = None;
        self.iterations = 0;
        self.starts = 0;
    }

    /// Keeps `o` (x in `buf.best_x`) if it ranks better than this worker's best.
    fn keep(&mut self, o: StartOutcome, th: Option<f64>) {
        if self.best.is_none_or(|(b, _)| rank(&o) < rank(&b)) {
            self.best = Some((o, th));
            self.buf.keep_x.copy_from_slice(&self.buf.best_x);
        }
    }

    /// Runs θ starts taken from the shared queue until done, budget, or enough solved.
    fn multistart(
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

    fn qp_index(&mut self, nlp: &GraspNlp, qs: &QpSettings) -> Result<usize, NlpError> {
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

    fn prepare(&mut self, nlp: &GraspNlp) {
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
    fn run_start(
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

fn trace() -> bool {
    static T: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *T.get_or_init(|| std::env::var_os("RGF_SQP_TRACE").is_some())
}

/// Prefer feasible (then lower cost), else lower violation.
fn better(mv: f64, f: f64, best: (f64, f64), tol: f64) -> bool {
    match (mv <= tol, best.0 <= tol) {
        (true, true) => f < best.1,
        (true, false) => true,
        (false, true) => false,
        (false, false) => mv < best.0,
    }
}

/// Ranking of start outcomes: solved by cost, then feasible by cost, then by violation.
fn rank(o: &StartOutcome) -> (u8, f64) {
    match o.status {
        Status::Solved => (0, o.f),
        _ if o.viol <= 1e-6 => (1, o.f),
        _ => (2, o.viol),
    }
}

/// Most active rows the cheap second-order correction handles (else it is skipped).
const MAX_ACTIVE: usize = 24;

/// Cheap second-order correction: the least-norm step δ = −Gᵀ(GGᵀ)⁻¹c that moves the
/// constraints active in the last QP (and those violated at the trial) back onto their
/// boundaries, with G their Jacobian at x and c their values at the trial x + d. Writes
/// x + d + δ (clamped to the limits) into `xt`. Returns false when it does not apply.
fn projection_correction(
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
fn copy_linearization(src: &Linearization, dst: &mut Linearization) {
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
fn shifted_linearization(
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

/// out = (kron(M, I) + blockdiag(B)) d.
fn hess_mul(nlp: &GraspNlp, blocks: &[[f64; 81]], d: &[f64], out: &mut [f64]) {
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
fn damped_bfgs(bm: &mut [f64; 81], s: &[f64], g_old: &[f64], g_new: &[f64]) {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller_kin::ControllerKin;
    use crate::problem::parse_problems;

    #[test]
    fn zero_budget_or_iterations_are_errors_not_panics() {
        let text = include_str!("../../testdata/planner-set/dev/single_000.json");
        let p = parse_problems(text).unwrap().0.remove(0);
        for (budget, iters, what) in [
            (Duration::ZERO, 100, "time budget is 0"),
            (Duration::from_millis(200), 0, "max_iter is 0"),
        ] {
            let settings = SqpSettings {
                time_budget: budget,
                max_iter: iters,
                ..SqpSettings::default()
            };
            let mut s = Solver::new(ControllerKin::dinova().unwrap(), settings);
            match s.solve(&p, None) {
                Err(NlpError::Settings(m)) => assert!(m.contains(what), "{m}"),
                other => panic!(
                    "expected a settings error, got {:?}",
                    other.map(|s| s.status)
                ),
            }
        }
    }
}
