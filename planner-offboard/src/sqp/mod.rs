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
//!
//! Here: the [`Solver`] (warm start, then the multi-start across worker threads, the final
//! evaluation) and its answer. `settings`: every knob; `starts`: the multi-start's
//! bookkeeping and stopping rule; `worker`: one start's iterations; `correction`: the
//! second-order correction; `curvature`: the QP Hessian's products and BFGS blocks.

use crate::kin::{Config, Kinematics, NQ};
use crate::nlp::{Constraint, GraspNlp, NlpError};
use crate::problem::{Problem, Status};
use nalgebra::{Matrix3, Vector3};
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

mod correction;
mod curvature;
mod settings;
mod starts;
mod worker;

pub use settings::{HessianMode, SqpSettings};
use starts::{rank, Shared, StartOutcome};
use worker::Worker;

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
    /// [`crate::alloc_count::CountingAlloc`] as the global allocator, as rgf-testkit's
    /// `rgf-planner-bench` and the allocation test install it; else 0).
    pub iteration_allocations: u64,
    /// Of those, inside Clarabel's `solve` and data updates.
    pub qp_allocations: u64,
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

fn trace() -> bool {
    static T: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *T.get_or_init(|| std::env::var_os("RGF_SQP_TRACE").is_some())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller_kin::ControllerKin;
    use crate::problem::parse_problems;

    #[test]
    fn zero_budget_or_iterations_are_errors_not_panics() {
        let text = include_str!("../../../testdata/planner-set/dev/single_000.json");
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
