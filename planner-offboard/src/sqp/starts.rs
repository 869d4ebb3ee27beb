//! The θ multi-start's bookkeeping: how each start ended, the ranking of outcomes, and the
//! stopping rule with sequential semantics shared by the worker threads.

use super::SqpSettings;
use crate::problem::Status;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Result of one start.
#[derive(Debug, Clone, Copy)]
pub(super) struct StartOutcome {
    pub(super) status: Status,
    pub(super) f: f64,
    pub(super) viol: f64,
    pub(super) iterations: u32,
    pub(super) mu: f64,
}

/// Counters shared by the multi-start workers.
#[derive(Debug, Default)]
pub(super) struct Shared {
    pub(super) next: AtomicUsize,
    pub(super) solved: AtomicUsize,
    pub(super) infeasible: AtomicUsize,
    pub(super) feasible_seen: AtomicBool,
    /// Finished starts by index in `thetas`.
    pub(super) finished: std::sync::Mutex<[Option<Finished>; MAX_STARTS]>,
}

/// Most θ starts the multi-start tracks.
pub(super) const MAX_STARTS: usize = 16;

/// How a start ended, for the multi-start's stopping rule.
#[derive(Debug, Clone, Copy)]
pub(super) struct Finished {
    pub(super) solved: bool,
    pub(super) infeasible: bool,
    pub(super) feasible: bool,
    pub(super) f: f64,
}

impl Shared {
    pub(super) fn record(&self, k: usize, o: &StartOutcome) {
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
    pub(super) fn skip(&self, k: usize) {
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
    pub(super) fn done(&self, st: &SqpSettings, k: Option<usize>) -> bool {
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

/// Prefer feasible (then lower cost), else lower violation.
pub(super) fn better(mv: f64, f: f64, best: (f64, f64), tol: f64) -> bool {
    match (mv <= tol, best.0 <= tol) {
        (true, true) => f < best.1,
        (true, false) => true,
        (false, true) => false,
        (false, false) => mv < best.0,
    }
}

/// Ranking of start outcomes: solved by cost, then feasible by cost, then by violation.
pub(super) fn rank(o: &StartOutcome) -> (u8, f64) {
    match o.status {
        Status::Solved => (0, o.f),
        _ if o.viol <= 1e-6 => (1, o.f),
        _ => (2, o.viol),
    }
}
