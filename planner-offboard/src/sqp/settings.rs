//! The SQP's settings: every tuning knob, with the defaults the README figures were measured with.

use crate::nlp::Convexification;
use crate::qp::QpSettings;
use std::time::Duration;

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
