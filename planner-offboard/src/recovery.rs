//! Recovery: what a robot does when its planner has found no feasible plan for a while, so
//! that no robot holds for ever. Without it an infeasible cycle sends nothing, the
//! controller's subgoal expires and the robot holds; a layout the planner cannot solve from
//! where the robot stands (a peer close beside it, a person in the way) then freezes it.
//!
//! Each robot decides from what it sees (its own plan status, its peers' published spheres),
//! with no messages between robots:
//!
//! ```text
//!                       a plan                        no plan for after_s
//!   Planning ◀──────────────────────── Relaxed ◀──── Planning ────┐
//!      ▲  └─ no plan for after_s, ─────────────────────────────┐   │ no plan for after_s and
//!      │     no peer within peer_gap_m outranks us             │   │ a peer within peer_gap_m
//!      │                                                       │   │ outranks us
//!      │ yield_s over (the clock of "no plan" restarts)        │   ▼
//!      └────────────────────────────────────────────────── Yielding (back off)
//! ```
//!
//! - **Relaxed**: the grasp candidate itself is the subgoal, for the fabric alone (what
//!   vanilla fabrics does). The fabric's collision guarantee does not depend on the planner
//!   (docs/safety.md), so a relaxed subgoal is safe; it is local, and may stall, but it moves
//!   the robot out of where the planner was stuck. The planner keeps trying every cycle and
//!   its first plan takes over.
//! - **Yielding**: the tool backs off `back_off_m` horizontally away from the object (from
//!   where it was when it started yielding), orientation free, for `yield_s`; the planner
//!   does not run. Then planning starts over.
//! - **People first**: while a moving obstacle's protective sphere (the planner's speed and
//!   separation radius) is within `peer_gap_m` the robot holds as before — that hold is the
//!   design, not a deadlock — and the clock starts again when the person stands or leaves.
//! - **Rank**: robots are ordered by namespace (byte order); the lower name goes first. Of
//!   two robots that block each other, the one a nearby peer outranks yields and the other
//!   goes relaxed, so one of them gets through. A robot blocked by no peer never yields.
//!
//! The machine is plain data advanced by [`Recovery::yielding`] (before the planner runs)
//! and [`Recovery::after_cycle`] (after it); the planner cycle
//! ([`crate::cycle::PlannerCycle::step`]) feeds it and turns its decision into a subgoal.

use serde::Deserialize;

/// `[recovery]` of `planner.toml`. Absent: no recovery (an infeasible cycle sends nothing).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecoveryConfig {
    /// No plan for this long (s) starts a recovery. (0, 60].
    pub after_s: f64,
    /// A peer sphere this close (m, surface to surface) to one of the planner's collision
    /// links counts as blocking. [0, 5].
    pub peer_gap_m: f64,
    /// How far the tool backs off when yielding (m, horizontal). (0, 2].
    pub back_off_m: f64,
    /// How long a yield lasts (s). (0, 60].
    pub yield_s: f64,
}

impl RecoveryConfig {
    /// Every problem, added to `e`, each naming its field.
    pub fn check(&self, e: &mut rgf_controller::config::FileErrors<'_>) {
        e.range(self.after_s, (0.0, true, 60.0), "recovery.after_s", "s");
        e.range(
            self.peer_gap_m,
            (0.0, false, 5.0),
            "recovery.peer_gap_m",
            "m",
        );
        e.range(
            self.back_off_m,
            (0.0, true, 2.0),
            "recovery.back_off_m",
            "m",
        );
        e.range(self.yield_s, (0.0, true, 60.0), "recovery.yield_s", "s");
    }
}

/// What the robot does this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Behaviour {
    /// Follows its plans (none this cycle: it holds).
    Planning,
    /// The candidate itself, for the fabric alone.
    Relaxed,
    /// Backs off until `until_s`, the tool toward `target` (world, m).
    Yielding {
        /// End of the yield (s, the cycle's clock).
        until_s: f64,
        /// The back-off tool position.
        target: [f64; 3],
    },
}

/// Counters, reported by the node and the simulator.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct RecoveryStats {
    /// Times the robot went relaxed.
    pub relaxed: u64,
    /// Times it yielded to a peer.
    pub yields: u64,
    /// Cycles it spent relaxed or yielding.
    pub recovery_cycles: u64,
}

/// The recovery machine of one robot.
#[derive(Debug, Clone)]
pub struct Recovery {
    cfg: RecoveryConfig,
    mode: Behaviour,
    /// Start of the current run of cycles without a plan (s).
    failing_since: Option<f64>,
    /// Counters.
    pub stats: RecoveryStats,
}

/// What the cycle saw besides its own plan status, for [`Recovery::after_cycle`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seen {
    /// Whether a peer within `peer_gap_m` outranks this robot.
    pub outranked_nearby: bool,
    /// Whether a moving obstacle's protective sphere is within `peer_gap_m`: the planner's
    /// hold for a walking person is by design (speed and separation), so no recovery
    /// overrides it; the clock of "no plan" starts once they are out of reach or stand.
    pub moving_nearby: bool,
    /// The tool position now (world, m).
    pub tool: [f64; 3],
    /// The grasp candidate's position (world, m).
    pub object: [f64; 3],
}

impl Recovery {
    /// A machine in [`Behaviour::Planning`].
    pub fn new(cfg: RecoveryConfig) -> Self {
        Self {
            cfg,
            mode: Behaviour::Planning,
            failing_since: None,
            stats: RecoveryStats::default(),
        }
    }

    /// The config.
    pub fn config(&self) -> &RecoveryConfig {
        &self.cfg
    }

    /// The current mode.
    pub fn mode(&self) -> Behaviour {
        self.mode
    }

    /// While a yield lasts at `now_s`: its back-off target (the cycle counts as a recovery
    /// cycle, and the planner does not run). Ends a yield whose time is over (planning
    /// again, the clock of "no plan" restarted) and then returns `None`, as when not
    /// yielding.
    pub fn yielding(&mut self, now_s: f64) -> Option<[f64; 3]> {
        let Behaviour::Yielding { until_s, target } = self.mode else {
            return None;
        };
        if now_s < until_s {
            self.stats.recovery_cycles += 1;
            return Some(target);
        }
        self.mode = Behaviour::Planning;
        self.failing_since = Some(now_s);
        None
    }

    /// Advances the machine after a cycle at `now_s` in which the planner ran (found a
    /// plan or not); returns the mode for this cycle.
    pub fn after_cycle(&mut self, now_s: f64, planned: bool, seen: &Seen) -> Behaviour {
        if planned || seen.moving_nearby {
            self.mode = Behaviour::Planning;
            self.failing_since = None;
            return self.mode;
        }
        let since = *self.failing_since.get_or_insert(now_s);
        if self.mode == Behaviour::Planning && now_s - since >= self.cfg.after_s {
            self.mode = if seen.outranked_nearby {
                self.stats.yields += 1;
                Behaviour::Yielding {
                    until_s: now_s + self.cfg.yield_s,
                    target: back_off(seen.tool, seen.object, self.cfg.back_off_m),
                }
            } else {
                self.stats.relaxed += 1;
                Behaviour::Relaxed
            };
        }
        if self.mode != Behaviour::Planning {
            self.stats.recovery_cycles += 1;
        }
        self.mode
    }
}

/// The tool position `d` further from the object horizontally; straight along x when the
/// tool is above the object.
pub fn back_off(tool: [f64; 3], object: [f64; 3], d: f64) -> [f64; 3] {
    let (dx, dy) = (tool[0] - object[0], tool[1] - object[1]);
    let n = dx.hypot(dy);
    let (ux, uy) = if n > 1e-6 {
        (dx / n, dy / n)
    } else {
        (1.0, 0.0)
    };
    [tool[0] + d * ux, tool[1] + d * uy, tool[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> RecoveryConfig {
        RecoveryConfig {
            after_s: 2.0,
            peer_gap_m: 0.5,
            back_off_m: 0.4,
            yield_s: 3.0,
        }
    }

    fn seen(outranked: bool) -> Seen {
        Seen {
            outranked_nearby: outranked,
            moving_nearby: false,
            tool: [1.0, 0.0, 0.8],
            object: [2.0, 0.0, 0.8],
        }
    }

    /// Runs cycles at 10 Hz from `t0` for `n` cycles with the given plan status.
    fn run(r: &mut Recovery, t0: f64, n: usize, planned: bool, s: &Seen) -> Vec<Behaviour> {
        (0..n)
            .map(|k| {
                let t = t0 + 0.1 * k as f64;
                if r.yielding(t).is_some() {
                    r.mode()
                } else {
                    r.after_cycle(t, planned, s)
                }
            })
            .collect()
    }

    #[test]
    fn holds_until_after_s_then_goes_relaxed_until_a_plan() {
        let mut r = Recovery::new(cfg());
        let modes = run(&mut r, 0.0, 30, false, &seen(false));
        // Cycles at 0.0 .. 1.9 s hold; at 2.0 s (0.1 · 20, to rounding) it goes relaxed.
        let first = modes.iter().position(|m| *m == Behaviour::Relaxed).unwrap();
        assert!((19..=21).contains(&first), "{first}");
        assert!(modes[..first].iter().all(|m| *m == Behaviour::Planning));
        assert!(modes[first..].iter().all(|m| *m == Behaviour::Relaxed));
        assert_eq!(r.stats.relaxed, 1);
        // A plan ends it at once, and the clock starts over.
        assert_eq!(r.after_cycle(3.0, true, &seen(false)), Behaviour::Planning);
        assert_eq!(r.after_cycle(3.1, false, &seen(false)), Behaviour::Planning);
        assert_eq!(r.after_cycle(4.0, false, &seen(false)), Behaviour::Planning);
        assert_eq!(r.after_cycle(5.2, false, &seen(false)), Behaviour::Relaxed);
        assert_eq!(r.stats.relaxed, 2);
    }

    #[test]
    fn an_outranked_robot_backs_off_for_yield_s_then_plans_again() {
        let mut r = Recovery::new(cfg());
        let modes = run(&mut r, 0.0, 25, false, &seen(true));
        let Some(Behaviour::Yielding { until_s, target }) = modes.last().copied() else {
            panic!("{modes:?}");
        };
        assert!((until_s - 5.0).abs() < 0.15, "{until_s}");
        // Away from the object (at x = 2), by back_off_m.
        assert!((target[0] - 0.6).abs() < 1e-12 && target[1] == 0.0 && target[2] == 0.8);
        assert_eq!(r.yielding(4.9), Some(target));
        assert_eq!(r.yielding(until_s), None);
        // Planning again with a fresh clock: holds before it recovers again.
        assert_eq!(
            r.after_cycle(until_s, false, &seen(true)),
            Behaviour::Planning
        );
        assert_eq!(r.stats.yields, 1);
    }

    #[test]
    fn a_plan_found_in_time_never_recovers() {
        let mut r = Recovery::new(cfg());
        for k in 0..100 {
            let t = 0.1 * k as f64;
            // Fails 15 of every 20 cycles (1.5 s runs), never for after_s.
            let planned = k % 20 >= 15;
            assert_eq!(r.yielding(t), None);
            assert_eq!(r.after_cycle(t, planned, &seen(true)), Behaviour::Planning);
        }
        assert_eq!(r.stats, RecoveryStats::default());
    }

    /// A person walking close: the robot holds however long it lasts, and the clock starts
    /// when they are gone; a relaxed robot returns to holding when someone walks up.
    #[test]
    fn a_walking_person_nearby_is_a_hold_not_a_deadlock() {
        let mut r = Recovery::new(cfg());
        let person = Seen {
            moving_nearby: true,
            ..seen(false)
        };
        assert!(run(&mut r, 0.0, 100, false, &person)
            .iter()
            .all(|m| *m == Behaviour::Planning));
        let after = run(&mut r, 10.0, 30, false, &seen(false));
        let first = after.iter().position(|m| *m == Behaviour::Relaxed).unwrap();
        assert!((19..=21).contains(&first), "{first}");
        assert_eq!(r.after_cycle(13.0, false, &person), Behaviour::Planning);
    }

    #[test]
    fn back_off_points_away_from_the_object() {
        let p = back_off([0.0, 1.0, 0.5], [0.0, 0.0, 0.7], 0.3);
        assert!((p[0]).abs() < 1e-12 && (p[1] - 1.3).abs() < 1e-12 && p[2] == 0.5);
        // Above the object: along x.
        assert_eq!(
            back_off([1.0, 1.0, 0.9], [1.0, 1.0, 0.7], 0.5),
            [1.5, 1.0, 0.9]
        );
    }

    #[test]
    fn every_bad_value_is_named() {
        let bad = RecoveryConfig {
            after_s: 0.0,
            peer_gap_m: -1.0,
            back_off_m: f64::NAN,
            yield_s: 1e9,
        };
        let mut e = rgf_controller::config::ConfigErrors::new();
        bad.check(&mut e.file("planner.toml"));
        for f in ["after_s", "peer_gap_m", "back_off_m", "yield_s"] {
            assert!(
                e.iter().any(|m| m
                    .to_string()
                    .starts_with(&format!("planner.toml: recovery.{f}: "))),
                "{e}"
            );
        }
        let mut ok = rgf_controller::config::ConfigErrors::new();
        cfg().check(&mut ok.file("planner.toml"));
        assert!(ok.is_empty(), "{ok}");
    }
}
