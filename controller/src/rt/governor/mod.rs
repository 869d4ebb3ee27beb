//! The braking governor: the last stage between the fabric and the drives. It scales the
//! fabric's command uniformly (the fabric's path is kept, only its speed changes) by the
//! largest factor s ∈ [0, 1] for which the robot can still stop clear of every obstacle.
//!
//! "Can stop" is judged in joint space, with the drives as they are: every DoF's driver
//! ramps its reference velocity toward the command at that DoF's acceleration limit
//! (robot.toml: the Kinova driver ramps joint_1..joint_4 at 0.34–0.86 rad/s², the Dingo
//! driver the base at 1 m/s² per body axis and 2 rad/s²), the command is clamped to the velocity limits,
//! and the measured motion trails the reference by an unknown lag in [0, `lag_s`]. For a
//! candidate s the governor predicts the *braking path*: the reference ramping one period
//! toward s·v, then every DoF ramping to rest at its own limit (so joints stop at
//! different times and the path bends; the chassis' yaw sweep is in it), and the robot
//! following it a lag behind — for its first lag seconds moving as the drives were told
//! that long ago (the reference history the governor keeps). One *lane* per lag, [`LANES`]
//! of them evenly over [0, `lag_s`]. Along every lane it runs forward kinematics at
//! [`SAMPLES`] points and requires every collision sphere to keep `margin` from every
//! obstacle, the obstacles moved on at their measured velocity, with each sample's
//! clearance reduced by half the sphere's possible travel to the neighbouring samples and
//! half its travel to the neighbouring lanes (so the path between samples and the lags
//! between lanes are covered too: a lag between two lanes can pass closer to a box's
//! corner than either, episode 4636 of the random worlds).
//!
//! Why this keeps the robot clear (by induction): if the path for s was clear at this
//! tick, the next tick's s = 0 lane for the lag the robot really has is that lane's
//! remainder (its first lag seconds come from the history, so they are what the last
//! tick predicted for them), so a clear choice always exists while the drives behave as
//! modelled and their lag lies within the lanes' cover. The other lanes restart from
//! the measured state and may end further on each tick: they can only make the check
//! stricter. Where even braking cannot keep a pair clear (an obstacle drives at the robot,
//! or the model was off) a scale may not bring that pair closer than braking would: the
//! robot's own motion never makes a contact deeper or sooner.
//!
//! Bounded work, no allocation: a pre-pass at the measured state keeps only the sphere–
//! obstacle pairs that any braking path could bring within the margin; in free space the
//! governor costs one forward-kinematics pass.

use crate::fabrics::{Obstacles, State, Touchable, MAX_OBSTACLES};
use crate::kinematics::{self, Data};
use crate::model::{Model, MAX_SPHERES};
use nalgebra::{SVector, Vector3};

const N: usize = rgf_hal::ROBOT_DOF;
type V = SVector<f64, N>;

/// Points along each braking path at which forward kinematics is checked.
pub const SAMPLES: usize = 8;
/// Lags checked per braking path, evenly spaced over [0, `lag_s`].
pub const LANES: usize = 3;
/// Control periods of the drives' modelled reference the governor keeps (the lag it can
/// model is at most this many periods: [`crate::rt::config::LoopConfig`] validation).
pub const HISTORY: usize = 64;
/// Bisection steps between a failing and a passing scale (resolution 1/2^STEPS).
const STEPS: usize = 5;
/// How much closer than the braking path a scale may bring a pair that braking cannot
/// keep clear (m): numerical slack only.
const TOLERANCE: f64 = 1e-4;

pub use rgf_hal::ramp::ramp;

/// World-frame base velocities (DoFs 0, 1) into the base's body frame at `yaw`, where its
/// driver ramps them (the Dingo's limits are per body axis); the other DoFs as they are.
fn to_drive(v: &V, yaw: f64) -> V {
    let (s, c) = yaw.sin_cos();
    let mut d = *v;
    d[0] = c * v[0] + s * v[1];
    d[1] = -s * v[0] + c * v[1];
    d
}

/// The inverse of [`to_drive`].
fn from_drive(d: &V, yaw: f64) -> V {
    to_drive(d, -yaw)
}

/// Settings of the governor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GovernorConfig {
    /// Control period (s).
    pub period_s: f64,
    /// How long the measured motion trails the drivers' reference (s).
    pub lag_s: f64,
    /// Clearance every sphere keeps at the end of any braking path (m).
    pub margin_m: f64,
}

/// One braking path: joint positions at the sample points, one lane per lag.
#[derive(Debug, Clone, Copy)]
struct Path {
    /// Per lane, joint positions at the sample points, the measured motion trailing the
    /// reference by the lane's lag: lane 0 by `lag_s` (the slowest to stop), the last by
    /// none (it stops sooner, and turns less), all at the same times.
    lanes: [[V; SAMPLES + 1]; LANES],
    /// Duration of the path (s).
    t_end: f64,
}

impl Path {
    /// Where the slowest lane comes to rest.
    fn rest(&self) -> V {
        self.lanes[0][SAMPLES]
    }
}

/// The governor's state: its own kinematics workspace and the drivers' reference
/// velocity as modelled from the commands sent.
#[derive(Debug, Clone)]
pub struct Governor {
    cfg: GovernorConfig,
    kin: Data<N>,
    accel: V,
    vmax: V,
    /// The drivers' reference velocity in their own frames (base: body-frame vx, vy, wz,
    /// which the Dingo driver holds while the chassis turns; arm: per joint).
    reference: Option<V>,
    /// The modelled reference at the last control instants, newest first: entry k is the
    /// reference k periods ago (entry 0 is `reference`; when it was seeded, every entry
    /// is the seed). The measured motion trails it, so a lane with lag d moves, for its
    /// first d seconds, as the drives were told d seconds before: with these, not with
    /// today's reference.
    history: [V; HISTORY + 1],
    /// This tick's reference k periods ago (`history`, its newest entry the reference the
    /// paths start from, the oldest held beyond it).
    past: [V; HISTORY + 1],
    /// ∫ of `past` from k periods ago to now, per DoF.
    behind: [V; HISTORY + 1],
    /// Per active pair: smallest predicted clearance along the braking path (s = 0).
    baseline: [f64; MAX_SPHERES * MAX_OBSTACLES],
    /// Active sphere–obstacle pairs of this tick.
    pairs: heapless::Vec<(u8, u8), { MAX_SPHERES * MAX_OBSTACLES }>,
    /// Lever of each DoF at each sphere: how far the sphere moves per unit of that DoF
    /// (1 for the prismatic base axes, the distance to the joint for revolute ones).
    lever: [[f64; N]; MAX_SPHERES],
    /// The (lane, sample) at which a scale failed last: checked first.
    first_check: (usize, usize),
    /// Scales tried in the last call.
    pub evaluations: u32,
    /// Smallest predicted clearance of the braking path (m, before the margin).
    pub predicted_clearance_m: f64,
    /// Where the last braking path (s = 0) ends: the predicted rest positions.
    pub predicted_rest: V,
}

/// Sub-intervals per sample interval over which the base's body-frame travel is rotated
/// into the world at the interval's mid-yaw.
const YAW_SUBSTEPS: usize = 4;

impl Governor {
    /// A governor for `model` (its acceleration and velocity limits).
    pub fn new(model: &Model<N>, cfg: GovernorConfig) -> Self {
        Self {
            cfg,
            kin: Data::new(model),
            accel: *model.acceleration_limit(),
            vmax: *model.velocity_limit(),
            reference: None,
            history: [V::zeros(); HISTORY + 1],
            past: [V::zeros(); HISTORY + 1],
            behind: [V::zeros(); HISTORY + 1],
            pairs: heapless::Vec::new(),
            baseline: [f64::INFINITY; MAX_SPHERES * MAX_OBSTACLES],
            lever: [[0.0; N]; MAX_SPHERES],
            first_check: (0, SAMPLES),
            evaluations: 0,
            predicted_clearance_m: f64::INFINITY,
            predicted_rest: V::zeros(),
        }
    }

    /// Forget the modelled reference (after a gap: it is re-seeded from the measurement).
    pub fn reset(&mut self) {
        self.reference = None;
    }

    /// The modelled reference velocity of the drivers, in their frames (base: body-frame
    /// vx, vy, wz; arm joints).
    pub fn reference(&self) -> Option<&V> {
        self.reference.as_ref()
    }

    /// Advances the modelled reference by one period of the drivers ramping toward
    /// `sent`, the command last written (`q`: the measured positions, for the base's yaw).
    /// The base driver got `sent` turned into its body frame at the yaw of that write and
    /// ramps its body-frame reference toward it; the reference stays in that frame (it
    /// turns with the chassis in the world).
    pub fn sent(&mut self, q: &V, qd_measured: &V, sent: &V) {
        let yaw = q[2];
        let r0 = self.reference.unwrap_or_else(|| to_drive(qd_measured, yaw));
        let dt = self.cfg.period_s;
        let target = to_drive(&self.clamp(sent), yaw);
        let r1 = V::from_fn(|j, _| ramp(r0[j], target[j], self.accel[j], dt).1);
        if self.reference.is_none() {
            self.history = [r0; HISTORY + 1];
        }
        self.history.copy_within(0..HISTORY, 1);
        self.history[0] = r1;
        self.reference = Some(r1);
    }

    /// Fills `past` and `behind` for this tick. `r` stands for the newest entry (the
    /// reference the paths start from). Between control instants the reference ramped at a constant
    /// rate, or reached its target and held it: it is taken as linear, which misplaces at
    /// most a·T²/8 per period (0.2 mm for the base at 25 Hz).
    fn integrate_history(&mut self, r: &V) {
        let dt = self.cfg.period_s;
        self.past = self.history;
        self.past[0] = *r;
        self.behind[0] = V::zeros();
        for k in 0..HISTORY {
            self.behind[k + 1] = self.behind[k] + (self.past[k] + self.past[k + 1]) * (0.5 * dt);
        }
    }

    /// ∫ of DoF `j`'s reference from `x` (s, ≤ 0) to now.
    fn since(&self, j: usize, x: f64) -> f64 {
        let dt = self.cfg.period_s;
        let u = (-x / dt).clamp(0.0, HISTORY as f64);
        let k = (u.floor() as usize).min(HISTORY - 1);
        let f = u - k as f64;
        let (a, b) = (self.past[k][j], self.past[k + 1][j]);
        self.behind[k][j] + dt * (f * a + 0.5 * f * f * (b - a))
    }

    /// One period of a controlled stop, `sent` being the command written last: every
    /// drive's modelled reference ramped toward rest at its own limit, in its own frame
    /// (the base's body frame), as the braking paths assume; the world command for that
    /// (at the yaw of `q`). It starts from the drives' reference, not from the last
    /// command: ramping down a command the drives have not reached yet would have them
    /// speed up first. `None` without a modelled reference (nothing sent yet, or reset).
    pub fn stop_step(&mut self, q: &V, sent: &V) -> Option<V> {
        self.reference?;
        self.sent(q, &V::zeros(), sent);
        let r = self.reference?;
        let dt = self.cfg.period_s;
        let next = V::from_fn(|j, _| ramp(r[j], 0.0, self.accel[j], dt).1);
        Some(from_drive(&next, q[2]))
    }

    fn clamp(&self, v: &V) -> V {
        V::from_fn(|j, _| v[j].clamp(-self.vmax[j], self.vmax[j]))
    }

    /// The braking path for world command `c` from `q` with drive-frame reference `r`:
    /// one period ramping from `r` toward `c` (turned into the body frame at the current
    /// yaw, as the driver gets it), then every DoF ramping to rest at its own limit; the
    /// measured motion trails that reference by an unknown lag in [0, `lag_s`], moving
    /// meanwhile as the drives were told that long before (the reference history). The
    /// base's body-frame travel is turned into the world along the path's own yaw (a
    /// turning chassis drives a curve). One lane per lag checked: a path that lags less
    /// turns less and can reach points the slow one does not.
    fn path(&self, q: &V, r: &V, c: &V) -> Path {
        let dt = self.cfg.period_s;
        let c = to_drive(c, q[2]);
        // The reference after the one period toward `c`, and when the last DoF is at rest.
        let mut u1 = V::zeros();
        let mut t_end = dt;
        for j in 0..N {
            u1[j] = ramp(r[j], c[j], self.accel[j], dt).1;
            if self.accel[j] > 0.0 {
                t_end = t_end.max(dt + u1[j].abs() / self.accel[j]);
            }
        }
        // Every lane over the slowest one's duration.
        let t_end = self.cfg.lag_s + t_end;
        let mut p = Path {
            lanes: [[*q; SAMPLES + 1]; LANES],
            t_end,
        };
        for (l, lane) in p.lanes.iter_mut().enumerate() {
            let lag = self.cfg.lag_s * (LANES - 1 - l) as f64 / (LANES - 1) as f64;
            *lane = self.lane(q, r, &c, &u1, lag, t_end);
        }
        p
    }

    /// One lane: the braking path with the measured motion trailing the reference by
    /// `lag` (s), sampled over `total` s; `c` is the command in the drives' frames, `u1`
    /// the reference one period on.
    fn lane(&self, q: &V, r: &V, c: &V, u1: &V, lag: f64, total: f64) -> [V; SAMPLES + 1] {
        let dt = self.cfg.period_s;
        let yaw0 = q[2];
        // Drive-frame travel of DoF j after t seconds: the reference of `lag` ago for
        // `lag` seconds (the history), then the ramps ahead.
        // Past `lag` the history part is all of `head`; the first period's ramp, once.
        let head = V::from_fn(|j, _| self.since(j, -lag));
        let first = V::from_fn(|j, _| ramp(r[j], c[j], self.accel[j], dt).0);
        let travel = |j: usize, t: f64| {
            let a = self.accel[j];
            let tr = (t - lag).max(0.0);
            let behind = if t < lag {
                head[j] - self.since(j, t - lag)
            } else {
                head[j]
            };
            behind
                + if tr <= dt {
                    ramp(r[j], c[j], a, tr).0
                } else {
                    first[j] + ramp(u1[j], 0.0, a, tr - dt).0
                }
        };
        let mut p = [*q; SAMPLES + 1];
        let (mut x, mut y) = (q[0], q[1]);
        let (mut bx, mut by) = (0.0, 0.0);
        let h = total / (SAMPLES * YAW_SUBSTEPS) as f64;
        for (m, sample) in p.iter_mut().enumerate().skip(1) {
            for k in 1..=YAW_SUBSTEPS {
                let t = h * ((m - 1) * YAW_SUBSTEPS + k) as f64;
                let (nx, ny) = (travel(0, t), travel(1, t));
                let mid = yaw0 + travel(2, t - 0.5 * h);
                let (sn, cs) = mid.sin_cos();
                let (dx, dy) = (nx - bx, ny - by);
                x += cs * dx - sn * dy;
                y += sn * dx + cs * dy;
                (bx, by) = (nx, ny);
            }
            let t = total * m as f64 / SAMPLES as f64;
            let mut qm = q + V::from_fn(|j, _| if j < 2 { 0.0 } else { travel(j, t) });
            qm[0] = x;
            qm[1] = y;
            *sample = qm;
        }
        p
    }

    /// Bound on how far sphere `i` moves for the joint step `dq`.
    fn travel(&self, i: usize, dq: &V) -> f64 {
        (0..N).map(|j| dq[j].abs() * self.lever[i][j]).sum()
    }

    /// Judges `path`: every active pair's smallest predicted clearance along it, minus
    /// margin and sampling allowance. With `floor` unset the per-pair values are stored
    /// (the braking path's baseline) and the smallest is returned; with it set, returns
    /// whether every pair keeps at least min(0, its baseline) − `floor` (stopping early at
    /// the first that does not: 1.0 passes, −1.0 fails).
    fn judge(
        &mut self,
        model: &Model<N>,
        obstacles: &Obstacles,
        path: &Path,
        floor: Option<f64>,
    ) -> f64 {
        let mut worst = f64::INFINITY;
        let zero = V::zeros();
        if floor.is_none() {
            for b in self.baseline.iter_mut().take(self.pairs.len()) {
                *b = f64::INFINITY;
            }
        }
        // Any order gives the same answer; the sample that failed last is looked at first,
        // then the lanes' far ends, where a failing scale mostly fails (fewer passes of
        // forward kinematics before a bisection step is decided).
        let first = self.first_check;
        let rest = (0..LANES)
            .flat_map(|l| (1..=SAMPLES).rev().map(move |m| (l, m)))
            .filter(move |&lm| lm != first);
        for (lane, m) in std::iter::once(first).chain(rest) {
            let qs = &path.lanes[lane];
            let t = path.t_end * m as f64 / SAMPLES as f64;
            kinematics::placements(model, &mut self.kin, &qs[m]);
            let before = qs[m] - qs[m - 1];
            let after = if m < SAMPLES { qs[m + 1] - qs[m] } else { zero };
            let lag_before = if lane > 0 {
                path.lanes[lane - 1][m] - qs[m]
            } else {
                zero
            };
            let lag_after = if lane + 1 < LANES {
                path.lanes[lane + 1][m] - qs[m]
            } else {
                zero
            };
            for (n, &(i, k)) in self.pairs.iter().enumerate() {
                let (i, k) = (usize::from(i), usize::from(k));
                let sp = &model.spheres()[i];
                let f = self.kin.frame(sp.frame);
                let p = f.position + f.rotation * sp.center;
                let o = &obstacles[k];
                // A moving obstacle counts both where it is and where it will be at its
                // measured velocity (it may stop, or its velocity be stale).
                let mut x = o.shape.surface_distance(&p);
                if o.velocity != Vector3::zeros() {
                    x = x.min(o.shape.translated(&(o.velocity * t)).surface_distance(&p));
                }
                // Half the sphere's travel to the neighbouring samples (the path between),
                // plus half its travel to the neighbouring lanes (the lags between).
                let allowance = 0.5 * self.travel(i, &before).max(self.travel(i, &after))
                    + 0.5 * self.travel(i, &lag_before).max(self.travel(i, &lag_after));
                let c = x - sp.radius - self.cfg.margin_m - allowance;
                match floor {
                    None => self.baseline[n] = self.baseline[n].min(c),
                    Some(tol) => {
                        if c < self.baseline[n].min(0.0) - tol {
                            self.first_check = (lane, m);
                            return -1.0;
                        }
                    }
                }
                worst = worst.min(c);
            }
        }
        if floor.is_some() {
            1.0
        } else {
            worst
        }
    }

    /// The pre-pass: levers at the measured state, and the pairs some braking path (the
    /// longer of s = 0 and s = 1, per DoF) could bring within the margin.
    fn select_pairs(
        &mut self,
        model: &Model<N>,
        obstacles: &Obstacles,
        touch: Touchable,
        q: &V,
        reach: &V,
        t: f64,
    ) {
        kinematics::placements(model, &mut self.kin, q);
        self.pairs.clear();
        for (i, sp) in model.spheres().iter().enumerate() {
            let f = self.kin.frame(sp.frame);
            let p = f.position + f.rotation * sp.center;
            let mask = model.frames()[sp.frame].dof_mask;
            for j in 0..N {
                self.lever[i][j] = if mask & (1 << j) == 0 {
                    0.0
                } else if model.is_revolute(j) {
                    (p - self.kin.frame_position(model.joint_frame(j))).norm()
                } else {
                    1.0
                };
            }
            let reach_i = self.travel(i, reach);
            for (k, o) in obstacles.iter().enumerate() {
                if touch.skips(model, i, k) {
                    continue;
                }
                let c = o.shape.surface_distance(&p) - sp.radius;
                if c - reach_i - o.velocity.norm() * t <= self.cfg.margin_m {
                    // Capacity is spheres × obstacles: cannot overflow.
                    let _ = self.pairs.push((i as u8, k as u8));
                }
            }
        }
    }

    /// The factor in [0, 1] for the fabric's command `v` at the measured state; `sent` is
    /// the command written last tick (it advances the modelled reference). The hand's
    /// spheres are not judged against the obstacles in `touch` (`fabrics/touch.rs`).
    pub fn scale(
        &mut self,
        model: &Model<N>,
        obstacles: &Obstacles,
        touch: Touchable,
        state: &State<N>,
        sent: &V,
        v: &V,
    ) -> f64 {
        let (q, qd) = (&state.q, &state.qd);
        self.sent(q, qd, sent);
        // The braking paths start from the modelled reference, or from the measured
        // velocity where that is faster the same way (the drives trail their reference
        // and the model can be off: never assume a slower robot than the one measured).
        let qd_drive = to_drive(qd, q[2]);
        let r0 = self.reference.unwrap_or(qd_drive);
        let r = V::from_fn(|j, _| {
            if r0[j] * qd_drive[j] > 0.0 && qd_drive[j].abs() > r0[j].abs() {
                qd_drive[j]
            } else {
                r0[j]
            }
        });
        self.integrate_history(&r);
        self.evaluations = 0;
        self.predicted_clearance_m = f64::INFINITY;
        if obstacles.is_empty() {
            return 1.0;
        }
        let full = self.clamp(v);
        let p1 = self.path(q, &r, &full);
        let p0 = self.path(q, &r, &V::zeros());
        self.predicted_rest = p0.rest();
        // Per DoF the farthest any sample of either path gets (a scale in between moves
        // each DoF between the two at every instant).
        let reach = V::from_fn(|j, _| {
            (1..=SAMPLES)
                .map(|m| {
                    let far = |p: &Path| {
                        p.lanes
                            .iter()
                            .map(|l| (l[m][j] - q[j]).abs())
                            .fold(0.0, f64::max)
                    };
                    far(&p1).max(far(&p0))
                })
                .fold(0.0, f64::max)
        });
        self.select_pairs(model, obstacles, touch, q, &reach, p1.t_end.max(p0.t_end));
        if self.pairs.is_empty() {
            return 1.0;
        }
        // The braking path (s = 0) first: its per-pair clearances are the baseline.
        // A scale passes when no pair ends closer than 0 or, where even braking cannot
        // keep a pair clear (an obstacle coming at the robot), closer than braking would
        // leave it: the robot's own motion never makes a contact more likely.
        self.evaluations = 1;
        let c0 = self.judge(model, obstacles, &p0, None);
        self.predicted_clearance_m = c0 + self.cfg.margin_m;
        // A static obstacle that even braking does not keep clear of means the model was
        // off (nothing else moves it closer): brake.
        let doomed_static = self.pairs.iter().enumerate().any(|(n, &(_, k))| {
            self.baseline[n] < 0.0 && obstacles[usize::from(k)].velocity == Vector3::zeros()
        });
        if doomed_static {
            return 0.0;
        }
        self.evaluations += 1;
        if self.judge(model, obstacles, &p1, Some(TOLERANCE)) > 0.0 {
            return 1.0;
        }
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..STEPS {
            let mid = 0.5 * (lo + hi);
            self.evaluations += 1;
            let pm = self.path(q, &r, &(full * mid));
            if self.judge(model, obstacles, &pm, Some(TOLERANCE)) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }
}

#[cfg(test)]
mod tests;
