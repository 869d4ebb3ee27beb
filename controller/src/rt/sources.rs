//! The obstacle sources the loop knows, aged every tick and merged into the fabric's set.
//!
//! A source is perception (`/<ns>/obstacles`) or one peer robot (`/<peer>/collision_spheres`,
//! its coarse proxy set). Each keeps its own snapshot and stamp; a snapshot replaces the
//! previous one of the same source only. Every tick:
//!
//! 1. **Age.** A source whose stamp is older than `input.max_age_s` is dropped (counted), so
//!    the robot stops avoiding where people *were* once perception goes quiet, and a dead
//!    peer's spheres go away.
//! 2. **Merge.** The fresh sources are concatenated in source order (perception, then peers
//!    by index). When they hold more than the fabric's [`MAX_OBSTACLES`], the ones nearest
//!    to any of the robot's collision spheres (signed surface distance at the measured
//!    state) are kept, ties broken by (source, index), so the result is deterministic; the
//!    rest are counted as dropped. Capacity never refuses a whole update.
//!
//! Fixed capacity, no allocation: [`MAX_PEERS`] peers, [`MAX_OBSTACLES`] obstacles per
//! source; the ranking uses an array on the struct.

use crate::fabrics::{Obstacle, Obstacles, Touchable, MAX_OBSTACLES};
use nalgebra::Vector3;
use rgf_hal::Time;

/// Peer robots the loop can take obstacles from.
pub const MAX_PEERS: usize = 4;
const SLOTS: usize = 1 + MAX_PEERS;

/// Where an obstacle snapshot came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// Perception: tables, people, anything seen (`/<ns>/obstacles`).
    Perception,
    /// Peer robot `k` (index into the controller's peer list, `< MAX_PEERS`).
    Peer(u8),
}

impl Source {
    fn slot(self) -> Option<usize> {
        match self {
            Source::Perception => Some(0),
            Source::Peer(k) if (k as usize) < MAX_PEERS => Some(1 + k as usize),
            Source::Peer(_) => None,
        }
    }
}

#[derive(Debug, Clone)]
struct Slot {
    stamp: Option<Time>,
    obstacles: heapless::Vec<Obstacle, MAX_OBSTACLES>,
}

/// What one merge did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MergeReport {
    /// Sources dropped this tick because they had gone stale.
    pub expired: u32,
    /// Obstacles of fresh sources left out for capacity (the farthest).
    pub dropped: u32,
}

/// Every source's latest snapshot.
#[derive(Debug, Clone)]
pub struct ObstacleSources {
    slots: [Slot; SLOTS],
    /// (distance, slot, index) of every fresh obstacle, for the ranking.
    rank: [(f64, u8, u8); SLOTS * MAX_OBSTACLES],
    /// The merged obstacles (indices into the last merge's output) from perception.
    perceived: Touchable,
}

impl Default for ObstacleSources {
    fn default() -> Self {
        Self::new()
    }
}

impl ObstacleSources {
    /// No sources yet.
    pub fn new() -> Self {
        const EMPTY: Slot = Slot {
            stamp: None,
            obstacles: heapless::Vec::new(),
        };
        Self {
            slots: [EMPTY; SLOTS],
            rank: [(0.0, 0, 0); SLOTS * MAX_OBSTACLES],
            perceived: Touchable::NONE,
        }
    }

    /// Replaces `source`'s snapshot. `false` for a peer index beyond [`MAX_PEERS`].
    pub fn accept(
        &mut self,
        source: Source,
        stamp: Time,
        obstacles: &heapless::Vec<Obstacle, MAX_OBSTACLES>,
    ) -> bool {
        let Some(k) = source.slot() else {
            return false;
        };
        self.slots[k].stamp = Some(stamp);
        self.slots[k].obstacles.clone_from(obstacles);
        true
    }

    /// Whether perception has a snapshot no older than the last [`Self::expire`] allowed.
    pub fn perception_fresh(&self) -> bool {
        self.slots[0].stamp.is_some()
    }

    /// Drops every source older than `max_age_s` at `now`; returns how many.
    pub fn expire(&mut self, now: Time, max_age_s: f64) -> u32 {
        let mut n = 0;
        for s in self.slots.iter_mut() {
            if s.stamp.is_some_and(|t| now.secs_since(t) > max_age_s) {
                s.stamp = None;
                s.obstacles.clear();
                n += 1;
            }
        }
        n
    }

    /// Merges the fresh sources into `out` (see the module doc). `spheres` yields the
    /// robot's collision spheres (world centre, radius) at the measured state; it is
    /// called only when the sources exceed the capacity. Returns how many were dropped.
    pub fn merge<I>(&mut self, out: &mut Obstacles, spheres: impl Fn() -> I) -> u32
    where
        I: Iterator<Item = (Vector3<f64>, f64)>,
    {
        out.clear();
        self.perceived = Touchable::NONE;
        let total: usize = self.slots.iter().map(|s| s.obstacles.len()).sum();
        if total <= MAX_OBSTACLES {
            let all = self.slots.iter().enumerate();
            for (k, o) in all.flat_map(|(k, s)| s.obstacles.iter().map(move |o| (k, o))) {
                if k == 0 {
                    self.perceived.insert(out.len());
                }
                if out.push(*o).is_err() {
                    break; // unreachable: total ≤ capacity
                }
            }
            return 0;
        }
        let mut n = 0;
        for (k, s) in self.slots.iter().enumerate() {
            for (i, o) in s.obstacles.iter().enumerate() {
                let d = spheres()
                    .map(|(c, r)| {
                        let d = o.shape.distance(&c);
                        d.core - d.core_radius - r
                    })
                    .fold(f64::INFINITY, f64::min);
                // NaN cannot occur (obstacles and state are checked finite); rank it last.
                let d = if d.is_nan() { f64::INFINITY } else { d };
                self.rank[n] = (d, k as u8, i as u8);
                n += 1;
            }
        }
        let rank = &mut self.rank[..n];
        rank.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        for &(_, k, i) in rank.iter() {
            if k == 0 && out.len() < MAX_OBSTACLES {
                self.perceived.insert(out.len());
            }
            if out
                .push(self.slots[k as usize].obstacles[i as usize])
                .is_err()
            {
                break; // full: the rest are the farthest
            }
        }
        (n - out.len()) as u32
    }

    /// Which obstacles of the last [`Self::merge`]'s output came from perception (the only
    /// ones a subgoal's touch may exempt: `fabrics/touch.rs`).
    pub fn perceived(&self) -> Touchable {
        self.perceived
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fabrics::Shape;

    fn sphere(x: f64) -> Obstacle {
        Obstacle::fixed(Shape::Sphere {
            center: Vector3::new(x, 0.0, 0.5),
            radius: 0.1,
        })
    }

    fn set(xs: impl Iterator<Item = f64>) -> heapless::Vec<Obstacle, MAX_OBSTACLES> {
        xs.map(sphere).collect()
    }

    fn x_of(o: &Obstacle) -> f64 {
        match o.shape {
            Shape::Sphere { center, .. } => center.x,
            _ => f64::NAN,
        }
    }

    #[test]
    fn stale_sources_go_away_every_tick_not_only_on_a_new_message() {
        let mut s = ObstacleSources::new();
        let t0 = Time::from_secs_f64(10.0);
        assert!(s.accept(Source::Perception, t0, &set([1.0].into_iter())));
        assert!(s.accept(Source::Peer(2), t0, &set([2.0, 3.0].into_iter())));
        assert!(!s.accept(Source::Peer(MAX_PEERS as u8), t0, &set([2.0].into_iter())));
        let mut out = Obstacles::new();
        assert_eq!(s.expire(Time::from_secs_f64(10.4), 0.5), 0);
        s.merge(&mut out, std::iter::empty);
        assert_eq!(out.len(), 3);
        // Only perception's obstacle may be exempted by a touch, not the peer's.
        let p = s.perceived();
        assert!(p.len() == 1 && p.contains(0), "{p:?}");
        assert!(s.perception_fresh());
        assert_eq!(s.expire(Time::from_secs_f64(10.6), 0.5), 2);
        s.merge(&mut out, std::iter::empty);
        assert!(out.is_empty());
        assert!(!s.perception_fresh());
    }

    #[test]
    fn over_capacity_keeps_the_nearest_to_any_robot_sphere() {
        let mut s = ObstacleSources::new();
        let t0 = Time::from_secs_f64(1.0);
        // Perception: far obstacles at x = 10..; peers: near ones at x = 0.5.., interleaved
        // so that source order and distance order differ.
        let far = set((0..20).map(|i| 10.0 + i as f64));
        let near = set((0..MAX_OBSTACLES).map(|i| 0.5 + 0.1 * i as f64));
        s.accept(Source::Perception, t0, &far);
        s.accept(Source::Peer(0), t0, &near);
        let mut out = Obstacles::new();
        // Two robot spheres: at the origin, and one at x = 12 (so obstacle 12 is nearest).
        let robot = || {
            [
                (Vector3::new(0.0, 0.0, 0.5), 0.2),
                (Vector3::new(12.0, 0.0, 0.5), 0.2),
            ]
            .into_iter()
        };
        let dropped = s.merge(&mut out, robot);
        assert_eq!(dropped as usize, 20);
        assert_eq!(out.len(), MAX_OBSTACLES);
        // Independent check: brute-force distances, the kept set is the smallest ones.
        let dist = |x: f64| (x.abs().min((x - 12.0).abs()) - 0.3).max(-1.0);
        let mut all: Vec<f64> = far.iter().chain(near.iter()).map(x_of).collect();
        all.sort_by(|a, b| dist(*a).total_cmp(&dist(*b)));
        let mut kept: Vec<f64> = out.iter().map(x_of).collect();
        let mut want = all[..MAX_OBSTACLES].to_vec();
        kept.sort_by(f64::total_cmp);
        want.sort_by(f64::total_cmp);
        assert_eq!(kept, want);
        assert!(
            kept.contains(&12.0),
            "the obstacle at the far robot sphere is kept"
        );
        // Ranked, perception's are where they landed: exactly the ones with x ≥ 10.
        let p = s.perceived();
        for (k, o) in out.iter().enumerate() {
            assert_eq!(p.contains(k), x_of(o) >= 10.0, "obstacle {k}");
        }
        assert!(!p.is_empty());
        // Deterministic: the same inputs give the same order.
        let mut again = Obstacles::new();
        s.merge(&mut again, robot);
        assert_eq!(out, again);
    }
}
