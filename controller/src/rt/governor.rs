//! The braking governor: the last stage between the fabric and the drives. It scales the
//! fabric's command uniformly (the fabric's path is kept, only its speed changes) by the
//! largest factor s ∈ [0, 1] for which the robot can still stop clear of every obstacle.
//!
//! "Can stop" is judged in joint space, with the drives as they are: every DoF's driver
//! ramps its reference velocity toward the command at that DoF's acceleration limit
//! (robot.toml: the Kinova driver ramps joint_1..joint_4 at 0.34–0.86 rad/s², the Dingo
//! driver the base at 1 m/s² per body axis and 2 rad/s²), the command is clamped to the velocity limits,
//! and the measured motion trails the reference by `lag_s`. For a candidate s the governor
//! predicts the *braking path*: `lag_s` more at the current reference velocity, one period
//! ramping toward s·v, then every DoF ramping to rest at its own limit (so joints stop at
//! different times and the path bends; the chassis' yaw sweep is in it). Along that path
//! it runs forward kinematics at [`SAMPLES`] points and requires every collision sphere to
//! keep `margin` from every obstacle, the obstacles moved on at their measured velocity,
//! with each sample's clearance reduced by half the sphere's possible travel to its
//! neighbours (so the path between samples is covered too).
//!
//! Why this keeps the robot clear (by induction): if the path for s was clear at this
//! tick, the next tick's path for s = 0 is that same path's remainder, so a clear choice
//! always exists while the drives behave as modelled. Where even braking cannot keep a
//! pair clear (an obstacle drives at the robot, or the model was off) a scale may not
//! bring that pair closer than braking would: the robot's own motion never makes a
//! contact deeper or sooner.
//!
//! Bounded work, no allocation: a pre-pass at the measured state keeps only the sphere–
//! obstacle pairs that any braking path could bring within the margin; in free space the
//! governor costs one forward-kinematics pass.

use crate::fabrics::{Obstacles, MAX_OBSTACLES};
use crate::kinematics::{self, Data};
use crate::model::{Model, MAX_SPHERES};
use nalgebra::{SVector, Vector3};

const N: usize = rgf_hal::ROBOT_DOF;
type V = SVector<f64, N>;

/// Points along each braking path at which forward kinematics is checked.
pub const SAMPLES: usize = 8;
/// Bisection steps between a failing and a passing scale (resolution 1/2^STEPS).
const STEPS: usize = 5;
/// How much closer than the braking path a scale may bring a pair that braking cannot
/// keep clear (m): numerical slack only.
const TOLERANCE: f64 = 1e-4;

/// Distance along a velocity ramp: from `v0` toward `target` at rate `a` for `t` seconds
/// (holding `target` once reached). Returns (distance, final velocity).
#[inline]
pub fn ramp(v0: f64, target: f64, a: f64, t: f64) -> (f64, f64) {
    if t <= 0.0 {
        return (0.0, v0);
    }
    let gap = target - v0;
    let t_reach = if a > 0.0 {
        gap.abs() / a
    } else {
        f64::INFINITY
    };
    if t <= t_reach {
        let v1 = v0 + gap.signum() * a * t;
        ((v0 + v1) * 0.5 * t, v1)
    } else {
        (
            (v0 + target) * 0.5 * t_reach + target * (t - t_reach),
            target,
        )
    }
}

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

/// One braking path: joint positions at the sample points.
#[derive(Debug, Clone, Copy)]
struct Path {
    /// Joint positions at the sample points, the measured motion trailing the reference
    /// by `lag_s` (the slowest to stop).
    q: [V; SAMPLES + 1],
    /// The same path without the lag, at the same times (it stops sooner, and turns less).
    fast: [V; SAMPLES + 1],
    /// Duration of the path (s).
    t_end: f64,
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
    /// Per active pair: smallest predicted clearance along the braking path (s = 0).
    baseline: [f64; MAX_SPHERES * MAX_OBSTACLES],
    /// Active sphere–obstacle pairs of this tick.
    pairs: heapless::Vec<(u8, u8), { MAX_SPHERES * MAX_OBSTACLES }>,
    /// Lever of each DoF at each sphere: how far the sphere moves per unit of that DoF
    /// (1 for the prismatic base axes, the distance to the joint for revolute ones).
    lever: [[f64; N]; MAX_SPHERES],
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
            pairs: heapless::Vec::new(),
            baseline: [f64::INFINITY; MAX_SPHERES * MAX_OBSTACLES],
            lever: [[0.0; N]; MAX_SPHERES],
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
        self.reference = Some(V::from_fn(|j, _| {
            ramp(r0[j], target[j], self.accel[j], dt).1
        }));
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
    /// a lag at `r`, one period ramping toward `c` (turned into the body frame at the
    /// current yaw, as the driver gets it), then every DoF ramping to rest at its own
    /// limit. The base's body-frame travel is turned into the world along the path's own
    /// yaw (a turning chassis drives a curve). The measured motion trails the reference by
    /// an unknown lag in [0, `lag_s`]: both extremes are kept (a path that lags less turns
    /// less and can reach points the slow one does not).
    fn path(&self, q: &V, r: &V, c: &V) -> Path {
        let mut p = self.path_with_lag(q, r, c, self.cfg.lag_s, None);
        p.fast = self.path_with_lag(q, r, c, 0.0, Some(p.t_end)).q;
        p
    }

    /// One braking path with the measured motion trailing the reference by `lag` (s),
    /// sampled over `total` s (default: until every DoF is at rest).
    fn path_with_lag(&self, q: &V, r: &V, c: &V, lag: f64, total: Option<f64>) -> Path {
        let dt = self.cfg.period_s;
        let yaw0 = q[2];
        let c = to_drive(c, yaw0);
        let mut u1 = V::zeros();
        let mut t_end = dt;
        for j in 0..N {
            u1[j] = ramp(r[j], c[j], self.accel[j], dt).1;
            if self.accel[j] > 0.0 {
                t_end = t_end.max(dt + u1[j].abs() / self.accel[j]);
            }
        }
        let total = total.unwrap_or(lag + t_end);
        // Drive-frame travel of DoF j after t seconds.
        let travel = |j: usize, t: f64| {
            let a = self.accel[j];
            let tr = (t - lag).max(0.0);
            r[j] * t.min(lag)
                + if tr <= dt {
                    ramp(r[j], c[j], a, tr).0
                } else {
                    ramp(r[j], c[j], a, dt).0 + ramp(u1[j], 0.0, a, tr - dt).0
                }
        };
        let mut p = Path {
            q: [*q; SAMPLES + 1],
            fast: [*q; SAMPLES + 1],
            t_end: total,
        };
        let (mut x, mut y) = (q[0], q[1]);
        let (mut bx, mut by) = (0.0, 0.0);
        let h = total / (SAMPLES * YAW_SUBSTEPS) as f64;
        for m in 1..=SAMPLES {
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
            p.q[m] = qm;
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
        for (lane, m) in (0..2).flat_map(|l| (1..=SAMPLES).map(move |m| (l, m))) {
            let qs = if lane == 0 { &path.q } else { &path.fast };
            let t = path.t_end * m as f64 / SAMPLES as f64;
            kinematics::forward(model, &mut self.kin, &qs[m], &zero);
            let before = qs[m] - qs[m - 1];
            let after = if m < SAMPLES { qs[m + 1] - qs[m] } else { zero };
            for (n, &(i, k)) in self.pairs.iter().enumerate() {
                let (i, k) = (usize::from(i), usize::from(k));
                let sp = &model.spheres()[i];
                let f = self.kin.frame(sp.frame);
                let p = f.position + f.rotation * sp.center;
                let o = &obstacles[k];
                // A moving obstacle counts both where it is and where it will be at its
                // measured velocity (it may stop, or its velocity be stale).
                let mut x = o.shape.distance(&p).surface();
                if o.velocity != Vector3::zeros() {
                    x = x.min(o.shape.translated(&(o.velocity * t)).distance(&p).surface());
                }
                // Half the sphere's travel to the neighbouring samples (the path between).
                let allowance = 0.5 * self.travel(i, &before).max(self.travel(i, &after));
                let c = x - sp.radius - self.cfg.margin_m - allowance;
                match floor {
                    None => self.baseline[n] = self.baseline[n].min(c),
                    Some(tol) => {
                        if c < self.baseline[n].min(0.0) - tol {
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
    fn select_pairs(&mut self, model: &Model<N>, obstacles: &Obstacles, q: &V, reach: &V, t: f64) {
        kinematics::forward(model, &mut self.kin, q, &V::zeros());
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
                let d = o.shape.distance(&p);
                let c = d.core - d.core_radius - sp.radius;
                if c - reach_i - o.velocity.norm() * t <= self.cfg.margin_m {
                    // Capacity is spheres × obstacles: cannot overflow.
                    let _ = self.pairs.push((i as u8, k as u8));
                }
            }
        }
    }

    /// The factor in [0, 1] for the fabric's command `v` at the measured state (`q`,
    /// `qd`); `sent` is the command written last tick (it advances the modelled reference).
    pub fn scale(
        &mut self,
        model: &Model<N>,
        obstacles: &Obstacles,
        q: &V,
        qd: &V,
        sent: &V,
        v: &V,
    ) -> f64 {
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
        self.evaluations = 0;
        self.predicted_clearance_m = f64::INFINITY;
        if obstacles.is_empty() {
            return 1.0;
        }
        let full = self.clamp(v);
        let p1 = self.path(q, &r, &full);
        let p0 = self.path(q, &r, &V::zeros());
        self.predicted_rest = p0.q[SAMPLES];
        // Per DoF the farthest any sample of either path gets (a scale in between moves
        // each DoF between the two at every instant).
        let reach = V::from_fn(|j, _| {
            (1..=SAMPLES)
                .map(|m| {
                    let far = |p: &Path| (p.q[m][j] - q[j]).abs().max((p.fast[m][j] - q[j]).abs());
                    far(&p1).max(far(&p0))
                })
                .fold(0.0, f64::max)
        });
        self.select_pairs(model, obstacles, q, &reach, p1.t_end.max(p0.t_end));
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
mod tests {
    use super::*;
    use crate::fabrics::{Obstacle, Shape};
    use nalgebra::Matrix3;

    fn model() -> Model<N> {
        let p = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/robot.toml");
        Model::load(std::path::Path::new(p)).expect("deploy model")
    }

    /// Closed loop for `secs`: every 40 ms the governor scales the wanted command `want`;
    /// in between, every DoF's drive ramps toward the scaled command at `model`'s limits
    /// times `drive_factor` (1 ms steps; the base's reference `r` in its body frame). Returns the smallest
    /// clearance between any sphere and `obstacle` along the way.
    fn closed_loop(want: V, obstacle: Shape, drive_factor: f64, governed: bool) -> f64 {
        let secs = 6.0;
        let m = model();
        let cfg = GovernorConfig {
            period_s: 0.04,
            lag_s: 0.0,
            margin_m: 0.01,
        };
        let mut g = Governor::new(&m, cfg);
        let mut obs = Obstacles::new();
        obs.push(Obstacle::fixed(obstacle)).expect("capacity");
        let mut kin = Data::new(&m);
        let mut q = V::zeros();
        q[4] = -0.28;
        q[5] = 1.3;
        let (mut r, mut sent) = (V::zeros(), V::zeros());
        let mut min_c = f64::INFINITY;
        let accel = m.acceleration_limit() * drive_factor;
        kinematics::forward(&m, &mut kin, &q, &V::zeros());
        kinematics::spheres(&m, &mut kin);
        let ee = kin.frame_position(m.ee_frame());
        let start = m
            .spheres()
            .iter()
            .enumerate()
            .map(|(i, sp)| {
                let d = obstacle.distance(&kin.spheres[i].p);
                d.core - d.core_radius - sp.radius
            })
            .fold(f64::INFINITY, f64::min);
        eprintln!("start: tool at {:?}, clearance {start:.3} m", ee.as_slice());
        for _ in 0..(secs / 0.04) as usize {
            let s = g.scale(&m, &obs, &q, &from_drive(&r, q[2]), &sent, &want);
            let s = if governed { s } else { 1.0 };
            sent = want * s;
            // The base driver turns the command into its body frame once per write and
            // ramps its body-frame reference toward it (which turns with the chassis).
            let cd = to_drive(&g.clamp(&sent), q[2]);
            for _ in 0..40 {
                r = V::from_fn(|j, _| ramp(r[j], cd[j], accel[j], 0.001).1);
                q += from_drive(&r, q[2]) * 0.001;
                kinematics::forward(&m, &mut kin, &q, &V::zeros());
                kinematics::spheres(&m, &mut kin);
                for (i, sp) in m.spheres().iter().enumerate() {
                    let d = obstacle.distance(&kin.spheres[i].p);
                    min_c = min_c.min(d.core - d.core_radius - sp.radius);
                }
            }
        }
        min_c
    }

    /// The three motions of issue #14: the base driving at full speed at a sphere at
    /// chassis height; the base driving past one while turning (the chassis' corners
    /// sweep); the arm's shoulder and elbow swinging the gripper down into a table top at
    /// full joint speed (their drives ramp at 0.43 and 0.34 rad/s²).
    fn cases() -> [(&'static str, V, Shape); 3] {
        let mut at = V::zeros();
        at[0] = 1.3;
        let mut past = V::zeros();
        past[0] = 1.0;
        past[2] = 1.5;
        let mut arm = V::zeros();
        arm[4] = 1.6;
        arm[5] = -1.6;
        let ball = |x: f64, y: f64| Shape::Sphere {
            center: Vector3::new(x, y, 0.3),
            radius: 0.22,
        };
        let table = Shape::Box {
            center: Vector3::new(0.85, 0.0, 0.175),
            rotation: Matrix3::identity(),
            half_extents: Vector3::new(0.3, 0.4, 0.175),
        };
        [
            ("at a ball", at, ball(1.6, 0.0)),
            ("past a ball, turning", past, ball(1.2, 0.5)),
            ("arm into a table", arm, table),
        ]
    }

    #[test]
    fn knowing_the_drives_ramps_the_robot_stops_clear() {
        for (name, want, obstacle) in cases() {
            let c = closed_loop(want, obstacle, 1.0, true);
            eprintln!("{name}: min clearance {c:.4} m");
            assert!(c > 0.0, "{name}: clearance {c:.4} m");
        }
    }

    /// The negative cases: ungoverned, every motion ends in contact; and a governor that
    /// believes the drives ramp three times faster than they do (as the old one did for
    /// the arm: 0.7 m/s² per sphere) lets the base hit the ball.
    #[test]
    fn ungoverned_or_assuming_faster_drives_ends_in_contact() {
        for (name, want, obstacle) in cases() {
            let c = closed_loop(want, obstacle, 1.0, false);
            eprintln!("{name}, ungoverned: min clearance {c:.4} m");
            assert!(
                c < 0.0,
                "{name}: clear ungoverned ({c:.4} m): the case tests nothing"
            );
        }
        let (name, want, obstacle) = cases()[0];
        let c = closed_loop(want, obstacle, 1.0 / 3.0, true);
        eprintln!("{name}, drives 3x slower than assumed: min clearance {c:.4} m");
        assert!(
            c < 0.0,
            "{name}: still clear ({c:.4} m): the ramps do not matter here"
        );
    }

    #[test]
    fn ramp_reaches_and_holds() {
        // 0 → 1 at 2 /s² reaches after 0.5 s (0.25 covered), then 0.5 s at 1.
        let (d, v) = ramp(0.0, 1.0, 2.0, 1.0);
        assert!((d - 0.75).abs() < 1e-12 && v == 1.0);
        // Braking from 1 at 0.5 /s²: 1 m after 2 s.
        let (d, v) = ramp(1.0, 0.0, 0.5, 5.0);
        assert!((d - 1.0).abs() < 1e-12 && v == 0.0);
        // Not there yet.
        let (d, v) = ramp(1.0, -1.0, 1.0, 0.5);
        assert!((v - 0.5).abs() < 1e-12 && (d - 0.375).abs() < 1e-12);
    }
}
