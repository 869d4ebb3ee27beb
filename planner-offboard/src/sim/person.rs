//! A scene's person: a walk along a polyline at constant speed, and when its motion
//! changes.
//!
//! Conventions: the person waits at the first waypoint until `start_delay_s`, then walks
//! the path at `speed` — a closed path `laps` times round (back to the first waypoint after
//! the last), an open one once at most (`laps` ≥ 1 walks it to its end; less stops part
//! way) — and stands where the walk ends. Its velocity is zero while it waits or stands.
//! Its motion *changes* when it sets off, at every waypoint where the direction turns, and
//! when it stops: [`ScenePerson::last_change`], what the safety benchmark's *unforeseen*
//! contact class needs (`rgf_controller::safety::score`).

use super::scenario::PersonShape;

/// A person of a scene.
#[derive(Debug, Clone)]
pub struct ScenePerson {
    /// Waypoints.
    pub path: Vec<[f64; 2]>,
    /// Closed path.
    pub closed: bool,
    /// Laps before stopping (an open path: walked once at most).
    pub laps: f64,
    /// Speed (m/s).
    pub speed: f64,
    /// Delay (s).
    pub start_delay_s: f64,
    /// Radius (m).
    pub radius: f64,
    /// Height (m).
    pub height: f64,
    /// Shape.
    pub shape: PersonShape,
}

/// Two directions closer than this (1 − cos) are one: no turn at the waypoint between.
const SAME_DIRECTION: f64 = 1e-9;

fn length(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

impl ScenePerson {
    fn segments(&self) -> Vec<([f64; 2], [f64; 2])> {
        let n = self.path.len();
        let mut s: Vec<_> = (0..n - 1)
            .map(|i| (self.path[i], self.path[i + 1]))
            .collect();
        if self.closed {
            s.push((self.path[n - 1], self.path[0]));
        }
        s
    }

    /// Length of one traversal of the path (m).
    pub fn path_length(&self) -> f64 {
        self.segments().iter().map(|&(a, b)| length(a, b)).sum()
    }

    /// Length of the whole walk (m).
    fn walk_length(&self) -> f64 {
        let laps = if self.closed {
            self.laps
        } else {
            self.laps.min(1.0)
        };
        laps.max(0.0) * self.path_length()
    }

    /// When the person stops (s).
    pub fn stop_time(&self) -> f64 {
        self.start_delay_s + self.walk_length() / self.speed
    }

    /// Position [x, y] and velocity [vx, vy] at time `t` (s since the run's start).
    pub fn at(&self, t: f64) -> ([f64; 2], [f64; 2]) {
        let len = self.path_length();
        let total = self.walk_length();
        let s_raw = ((t - self.start_delay_s) * self.speed).max(0.0);
        let moving = t >= self.start_delay_s && s_raw < total && len > 0.0;
        let mut s = s_raw.min(total);
        if self.closed && len > 0.0 {
            s %= len;
            if s_raw >= total && total > 0.0 && (total % len) == 0.0 {
                s = 0.0;
            }
        }
        for (a, b) in self.segments() {
            let l = length(a, b);
            if s <= l || l == 0.0 {
                let f = if l > 0.0 { s / l } else { 0.0 };
                let p = [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])];
                let v = if moving && l > 0.0 {
                    [
                        self.speed * (b[0] - a[0]) / l,
                        self.speed * (b[1] - a[1]) / l,
                    ]
                } else {
                    [0.0, 0.0]
                };
                return (p, v);
            }
            s -= l;
        }
        let last = *self.path.last().expect(">= 2 waypoints");
        let p = if self.closed { self.path[0] } else { last };
        (p, [0.0, 0.0])
    }

    /// The last time at or before `t` (s) the motion changed — set off, turned at a
    /// waypoint, stopped; `None` while it has not set off (or never walks).
    pub fn last_change(&self, t: f64) -> Option<f64> {
        let (len, total) = (self.path_length(), self.walk_length());
        if t < self.start_delay_s || total <= 0.0 || self.speed <= 0.0 {
            return None;
        }
        let walked = (t - self.start_delay_s) * self.speed;
        if walked >= total {
            return Some(self.stop_time());
        }
        // The lap under way began at the first waypoint: a set-off or, closed, a turn there
        // (a closed path's first waypoint turns unless the last segment runs straight on).
        let lap = (walked / len).floor();
        let in_lap = walked - lap * len;
        let segs: Vec<_> = self
            .segments()
            .into_iter()
            .filter(|&(a, b)| length(a, b) > 0.0)
            .collect();
        let dir = |(a, b): ([f64; 2], [f64; 2])| {
            let l = length(a, b);
            [(b[0] - a[0]) / l, (b[1] - a[1]) / l]
        };
        let turns = |u: [f64; 2], v: [f64; 2]| 1.0 - (u[0] * v[0] + u[1] * v[1]) > SAME_DIRECTION;
        let first_lap_start = lap == 0.0
            || segs
                .last()
                .zip(segs.first())
                .is_none_or(|(&l, &f)| turns(dir(l), dir(f)));
        let mut changed = first_lap_start.then_some(0.0);
        let mut s = 0.0;
        for w in segs.windows(2) {
            s += length(w[0].0, w[0].1);
            if s > in_lap {
                break;
            }
            if turns(dir(w[0]), dir(w[1])) {
                changed = Some(s);
            }
        }
        let at = |s: f64| self.start_delay_s + (lap * len + s) / self.speed;
        match changed {
            Some(s) => Some(at(s)),
            // Straight on round the lap start: the change is from an earlier lap.
            None => self.last_change(at(0.0) - 1e-9),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn person(path: Vec<[f64; 2]>, closed: bool, laps: f64) -> ScenePerson {
        ScenePerson {
            path,
            closed,
            laps,
            speed: 1.0,
            start_delay_s: 1.0,
            radius: 0.25,
            height: 1.7,
            shape: PersonShape::Capsule,
        }
    }

    #[test]
    fn person_walks_then_stops() {
        let p = person(
            vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
            true,
            1.5,
        );
        assert_eq!(p.at(0.5), ([0.0, 0.0], [0.0, 0.0]), "waiting");
        // Walking from the start delay on, its first instant included (the planner
        // sees a person who starts the run walking as moving at t = 0).
        assert_eq!(p.at(1.0), ([0.0, 0.0], [1.0, 0.0]));
        let (pos, v) = p.at(2.5);
        assert!((pos[0] - 1.0).abs() < 1e-12 && (pos[1] - 0.5).abs() < 1e-12);
        assert!((v[1] - 1.0).abs() < 1e-12);
        assert!((p.stop_time() - 7.0).abs() < 1e-12);
        let (pos, v) = p.at(100.0);
        assert!(
            (pos[0] - 1.0).abs() < 1e-9 && (pos[1] - 1.0).abs() < 1e-9,
            "{pos:?}"
        );
        assert_eq!(v, [0.0, 0.0]);
    }

    /// An open path is walked once: at its end the person stands, with zero velocity, even
    /// with laps to spare (it used to stand there reporting its last segment's velocity).
    #[test]
    fn an_open_path_ends_standing() {
        let p = person(vec![[0.0, 0.0], [2.0, 0.0]], false, 3.0);
        assert!((p.stop_time() - 3.0).abs() < 1e-12);
        assert_eq!(p.at(2.0), ([1.0, 0.0], [1.0, 0.0]));
        assert_eq!(p.at(3.5), ([2.0, 0.0], [0.0, 0.0]));
        assert_eq!(p.last_change(5.0), Some(3.0));
    }

    /// The changes, checked against the velocity itself: sampled finely, the velocity
    /// jumps exactly at the times `last_change` reports, and nowhere else.
    #[test]
    fn the_last_change_is_where_the_velocity_jumps() {
        let paths = [
            person(vec![[-2.4, 1.1], [0.0, 1.1]], true, 3.0),
            person(
                vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
                true,
                1.5,
            ),
            // A straight waypoint in the middle is no change.
            person(vec![[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]], false, 1.0),
            person(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], false, 0.6),
            // Closed, straight on through its first waypoint: no change at a lap's start.
            person(
                vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [-1.0, 1.0], [-1.0, 0.0]],
                true,
                2.5,
            ),
        ];
        for p in &paths {
            let dt = 1e-3;
            let mut jumps = Vec::new();
            let mut prev = p.at(0.0).1;
            for k in 1..20_000 {
                let t = k as f64 * dt;
                let v = p.at(t).1;
                if (v[0] - prev[0]).abs() + (v[1] - prev[1]).abs() > 1e-6 {
                    jumps.push(t);
                }
                prev = v;
            }
            assert!(!jumps.is_empty());
            for k in 0..20_000 {
                // Away from the jumps (each is known to one sample).
                let t = k as f64 * dt + dt / 2.0;
                if jumps.iter().any(|j| (j - t).abs() < 2.0 * dt) {
                    continue;
                }
                let expect = jumps.iter().rev().find(|&&j| j <= t);
                let got = p.last_change(t);
                match (expect, got) {
                    (None, None) => {}
                    (Some(&j), Some(g)) => assert!((j - g).abs() <= 1.5 * dt, "t {t}: {g} vs {j}"),
                    _ => panic!("t {t}: {got:?} vs {expect:?} ({:?})", p.path),
                }
            }
        }
    }
}
