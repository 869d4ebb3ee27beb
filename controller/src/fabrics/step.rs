//! The fabric step as a pipeline of named stages, one function each, run in this order by
//! [`Fabric::step`](super::Fabric::step):
//!
//! 1. [`check_inputs`]: NaN/∞ in the state, goal or `dt`, unknown frames and invalid
//!    obstacles are refused with a [`StepError`] before anything is computed.
//! 2. [`sphere_motion`]: from the kinematics pass, every robot sphere's centre, velocity
//!    and J̇q̇ (its Jacobian only later, for spheres that get an active leaf).
//! 3. [`obstacle_leaves`]: a barrier leaf per robot sphere × obstacle, summed in the
//!    sphere's 3-D task space and pulled back once per sphere (Jᵀ A J, Jᵀ b).
//! 4. `self_collision_leaves` (in `self_collision.rs`): a rank-1 update per
//!    self-collision pair in reach.
//! 5. [`joint_limit_leaves`]: diagonal updates, lower and upper bound of each limited DoF.
//! 6. [`forcing`]: the attractor tasks added to a copy of the geometry (the forced system).
//! 7. [`root`]: the Cholesky solves, energization and damping: q̈ before the cut-off.
//! 8. [`command`]: the reference cut-off and the limit-clamped velocity command.
//!
//! Stages 3–5 add into one [`Geometry`] (metric, force, energy force); stages 3–4 record
//! what they find in the [`StepReport`]. The arithmetic, and its order, is that of the
//! single function this replaced: the outputs are bit-identical.

use super::{
    clamp_velocity, finite, leaf, pull_back_sphere, Command, DistanceConvention, FabricData,
    FabricParams, ForcingType, Goal, LeafId, Obstacle, Root, Shape, SphereWs, State, StepError,
    StepReport, TaskMap, Touchable, MAX_OBSTACLES,
};
use crate::kinematics::{self, AxisKin, Data, PointKin};
use crate::model::{JointMotion, Model};
use nalgebra::{SMatrix, SVector, Vector3};

/// The geometry summed over the leaves, in joint space: metric (upper triangle until
/// symmetrized), force and energy force.
#[derive(Debug, Clone, Copy)]
pub(super) struct Geometry<const N: usize> {
    pub(super) m: SMatrix<f64, N, N>,
    pub(super) f: SVector<f64, N>,
    pub(super) fe: SVector<f64, N>,
}

impl<const N: usize> Geometry<N> {
    /// The base energy's metric (`base_inertia`·I), no force.
    pub(super) fn new(base_inertia: f64) -> Self {
        Self {
            m: SMatrix::<f64, N, N>::identity() * base_inertia,
            f: SVector::zeros(),
            fe: SVector::zeros(),
        }
    }
}

/// The forced system: the geometry plus the attractors.
#[derive(Debug, Clone, Copy)]
pub(super) struct Forced<const N: usize> {
    m: SMatrix<f64, N, N>,
    f: SVector<f64, N>,
    /// Σ Jᵀ ẋ_target (moving goals).
    v_target: SVector<f64, N>,
    /// The primary task's error norm (the damper's distance to the goal).
    primary_err: f64,
}

impl StepReport {
    /// Keeps `clearance` and its leaf if it is the smallest so far (the first of equals).
    #[inline]
    pub(super) fn note(&mut self, clearance: f64, leaf: LeafId) {
        if clearance < self.min_clearance {
            self.min_clearance = clearance;
            self.min_leaf = leaf;
        }
    }
}

/// Stage 1: refuses non-finite inputs, goal tasks on unknown frames and invalid obstacles.
pub(super) fn check_inputs<const N: usize>(
    model: &Model<N>,
    state: &State<N>,
    goal: &Goal,
    obstacles: &[Obstacle],
    dt: f64,
) -> Result<(), StepError> {
    if !finite(&state.q) {
        return Err(StepError::NonFinite("q"));
    }
    if !finite(&state.qd) {
        return Err(StepError::NonFinite("qdot"));
    }
    if !(dt.is_finite() && dt >= 0.0) {
        return Err(StepError::NonFinite("dt"));
    }
    for t in &goal.tasks {
        if !(finite(&t.target)
            && finite(&t.velocity)
            && finite(&t.acceleration)
            && t.weight.is_finite())
        {
            return Err(StepError::NonFinite("goal"));
        }
        let nf = model.frames().len();
        let ok = match t.map {
            TaskMap::Point { frame, offset } => frame < nf && finite(&offset),
            TaskMap::Relative { child, parent } => child < nf && parent < nf,
            TaskMap::Axis { frame, axis } => frame < nf && finite(&axis),
        };
        if !ok {
            return Err(StepError::BadGoal);
        }
    }
    for (i, o) in obstacles.iter().enumerate() {
        if !o.is_valid() {
            return Err(StepError::BadObstacle(i));
        }
    }
    Ok(())
}

/// Stage 2: every sphere's centre, velocity and J̇q̇ from its frame's motion (after
/// `kinematics::forward` on `data.kin`); the per-sphere sums cleared.
pub(super) fn sphere_motion<const N: usize>(model: &Model<N>, data: &mut FabricData<N>) {
    let frames = model.frames();
    for (si, s) in model.spheres().iter().enumerate() {
        let f = data.kin.frame(s.frame);
        let r = f.rotation * s.center;
        let w_r = f.omega.cross(&r);
        let mask = frames[s.frame].dof_mask;
        let ws = &mut data.ws[si];
        ws.p = f.position + r;
        ws.pd = f.velocity + w_r;
        ws.jdqd = f.accel + f.alpha.cross(&r) + f.omega.cross(&w_r);
        ws.mask = mask;
        ws.cols = (64 - mask.leading_zeros() as usize).min(N);
        ws.has_j = false;
        ws.active = false;
        ws.a = [0.0; 6];
        ws.b = Vector3::zeros();
        ws.be = Vector3::zeros();
    }
}

/// Sphere obstacles of one step, structure of arrays.
#[derive(Debug, Clone, Copy)]
struct SphereSoa {
    n: usize,
    cx: [f64; MAX_OBSTACLES],
    cy: [f64; MAX_OBSTACLES],
    cz: [f64; MAX_OBSTACLES],
    r: [f64; MAX_OBSTACLES],
    idx: [u16; MAX_OBSTACLES],
}

impl Default for SphereSoa {
    fn default() -> Self {
        Self {
            n: 0,
            cx: [0.0; MAX_OBSTACLES],
            cy: [0.0; MAX_OBSTACLES],
            cz: [0.0; MAX_OBSTACLES],
            r: [0.0; MAX_OBSTACLES],
            idx: [0; MAX_OBSTACLES],
        }
    }
}

/// The sphere obstacles (the common case) but those in `skip`, in structure-of-arrays
/// form, so the distance pass over them vectorizes; whether other shapes (or spheres
/// beyond the capacity) are present, which take the general path.
fn sphere_obstacles(obstacles: &[Obstacle], skip: Touchable) -> (SphereSoa, bool) {
    let mut soa = SphereSoa::default();
    let mut others = false;
    for (oi, o) in obstacles.iter().enumerate() {
        if skip.contains(oi) {
            continue;
        }
        match o.shape {
            Shape::Sphere { center, radius } if oi < MAX_OBSTACLES => {
                let k = soa.n;
                soa.cx[k] = center.x;
                soa.cy[k] = center.y;
                soa.cz[k] = center.z;
                soa.r[k] = radius;
                soa.idx[k] = oi as u16;
                soa.n += 1;
            }
            _ => others = true,
        }
    }
    (soa, others)
}

/// Stage 3: the obstacle leaves, accumulated per robot sphere in its 3-D task space and
/// pulled back into `geo` once per sphere with an active leaf.
pub(super) fn obstacle_leaves<const N: usize>(
    p: &FabricParams,
    model: &Model<N>,
    data: &mut FabricData<N>,
    obstacles: &[Obstacle],
    touch: Touchable,
    geo: &mut Geometry<N>,
    report: &mut StepReport,
) {
    let (soa, others) = sphere_obstacles(obstacles, Touchable::NONE);
    // The hand's view: without the obstacles it may touch (`fabrics/touch.rs`; only
    // spheres within the capacity are ever touchable, so the other shapes are the same).
    let hand = if touch.is_empty() {
        soa
    } else {
        sphere_obstacles(obstacles, touch).0
    };
    for (si, s) in model.spheres().iter().enumerate() {
        let ws = &mut data.ws[si];
        let soa = if model.is_hand_sphere(si) {
            &hand
        } else {
            &soa
        };
        let mut active = sphere_leaves(p, ws, si, s.radius, soa, obstacles, report);
        if others {
            active += shape_leaves(p, ws, si, s.radius, obstacles, report);
        }
        report.active_leaves += active;
        if ws.active {
            ws.ensure_j(model, &data.kin, s);
            pull_back_sphere(ws, &mut geo.m, &mut geo.f, &mut geo.fe);
        }
    }
}

/// Robot sphere `si` (workspace `ws`, radius `radius_s`) against the sphere obstacles; the
/// active leaves.
fn sphere_leaves<const N: usize>(
    p: &FabricParams,
    ws: &mut SphereWs<N>,
    si: usize,
    radius_s: f64,
    soa: &SphereSoa,
    obstacles: &[Obstacle],
    report: &mut StepReport,
) -> usize {
    let ns = soa.n;
    let mut dist = [0.0f64; MAX_OBSTACLES];
    for ((((d, cx), cy), cz), _) in dist[..ns]
        .iter_mut()
        .zip(&soa.cx[..ns])
        .zip(&soa.cy[..ns])
        .zip(&soa.cz[..ns])
        .zip(&soa.r[..ns])
    {
        let (dx, dy, dz) = (ws.p.x - cx, ws.p.y - cy, ws.p.z - cz);
        *d = (dx * dx + dy * dy + dz * dz).sqrt();
    }
    let cb = &p.collision;
    let mut active = 0;
    for k in 0..ns {
        let (n, radius) = (dist[k], soa.r[k]);
        let clearance = n - radius - radius_s;
        report.note(
            clearance,
            LeafId::Obstacle {
                sphere: si as u16,
                obstacle: soa.idx[k],
            },
        );
        let (x, inv_scale) = match p.distance {
            DistanceConvention::Normalized => {
                let inv = 1.0 / (radius_s + radius);
                (n * inv - 1.0, inv)
            }
            DistanceConvention::Plain => (clearance, 1.0),
        };
        if x >= cb.support {
            continue;
        }
        let o = &obstacles[soa.idx[k] as usize];
        let dv = ws.p - Vector3::new(soa.cx[k], soa.cy[k], soa.cz[k]);
        let (normal, inv_n) = if n > 0.0 {
            let inv_n = 1.0 / n;
            (dv * inv_n, inv_n)
        } else {
            (Vector3::z(), 0.0)
        };
        let dd = ws.pd - o.velocity;
        let g = normal * inv_scale;
        let xd = g.dot(&dd);
        let n_dd = normal.dot(&dd);
        let curv = (normal.dot(&(ws.jdqd - o.acceleration))
            + (dd.norm_squared() - n_dd * n_dd) * inv_n)
            * inv_scale;
        if ws.add_leaf(cb, p, &g, x, xd, curv) {
            active += 1;
        }
    }
    active
}

/// Robot sphere `si` against the obstacles of other shapes (boxes, capsules, planes; and
/// spheres beyond the capacity); the active leaves.
fn shape_leaves<const N: usize>(
    p: &FabricParams,
    ws: &mut SphereWs<N>,
    si: usize,
    radius_s: f64,
    obstacles: &[Obstacle],
    report: &mut StepReport,
) -> usize {
    let mut active = 0;
    for (oi, o) in obstacles.iter().enumerate() {
        if oi < MAX_OBSTACLES && matches!(o.shape, Shape::Sphere { .. }) {
            continue;
        }
        let barrier = if matches!(o.shape, Shape::Plane { .. }) {
            &p.plane
        } else {
            &p.collision
        };
        // The scalar distance first (bit for bit the full one's surface distance): most
        // pairs lie beyond the barrier's support, and need no normal or curvature.
        let clearance = o.shape.surface_distance(&ws.p) - radius_s;
        report.note(
            clearance,
            LeafId::Obstacle {
                sphere: si as u16,
                obstacle: oi as u16,
            },
        );
        let metric = !matches!(
            (p.distance, o.shape),
            (DistanceConvention::Normalized, Shape::Sphere { .. })
        );
        if metric && clearance >= barrier.support {
            continue;
        }
        let d = o.shape.distance(&ws.p);
        let (x, inv_scale) = match p.distance {
            DistanceConvention::Normalized if d.is_sphere => {
                let inv = 1.0 / (radius_s + d.core_radius);
                (d.core * inv - 1.0, inv)
            }
            _ => (clearance, 1.0),
        };
        if x >= barrier.support {
            continue;
        }
        let dd = ws.pd - o.velocity;
        let g = d.normal * inv_scale;
        let xd = g.dot(&dd);
        let curv = (d.normal.dot(&(ws.jdqd - o.acceleration)) + d.curvature_term(&dd)) * inv_scale;
        if ws.add_leaf(barrier, p, &g, x, xd, curv) {
            active += 1;
        }
    }
    active
}

/// Stage 5: the joint-limit leaves, x = q − q_min (J = +eᵢ) and x = q_max − q (J = −eᵢ),
/// for every DoF but unlimited revolute ones.
pub(super) fn joint_limit_leaves<const N: usize>(
    p: &FabricParams,
    model: &Model<N>,
    state: &State<N>,
    geo: &mut Geometry<N>,
) {
    let lb = &p.limit;
    let (q, qd) = (&state.q, &state.qd);
    for i in 0..N {
        if let JointMotion::Revolute { limited: false, .. } =
            model.frames()[model.joint_frame(i)].motion
        {
            continue;
        }
        let lo = leaf::barrier(lb, (q[i] - model.lower()[i]).max(p.x_floor), qd[i]);
        let hi = leaf::barrier(lb, (model.upper()[i] - q[i]).max(p.x_floor), -qd[i]);
        geo.m[(i, i)] += lo.m + hi.m;
        geo.f[i] += lo.f - hi.f;
        geo.fe[i] += lo.fe - hi.fe;
    }
}

/// Stage 6: the attractor tasks (the forced part) on a copy of the symmetrized geometry.
pub(super) fn forcing<const N: usize>(
    p: &FabricParams,
    model: &Model<N>,
    kin: &Data<N>,
    goal: &Goal,
    geo: &Geometry<N>,
) -> Forced<N> {
    let sigma = p.curvature_sign;
    let mut forced = Forced {
        m: geo.m,
        f: geo.f,
        v_target: SVector::zeros(),
        primary_err: 0.0,
    };
    let mut pk = PointKin::<N>::default();
    let mut pk2 = PointKin::<N>::default();
    let mut ak = AxisKin::<N>::default();
    for (ti, t) in goal.tasks.iter().enumerate() {
        let (value, j, jdqd) = match t.map {
            TaskMap::Point { frame, offset } => {
                kinematics::point(model, kin, frame, &offset, &mut pk);
                (pk.p, pk.j, pk.jdqd)
            }
            TaskMap::Relative { child, parent } => {
                kinematics::point(model, kin, child, &Vector3::zeros(), &mut pk);
                kinematics::point(model, kin, parent, &Vector3::zeros(), &mut pk2);
                (pk.p - pk2.p, pk.j - pk2.j, pk.jdqd - pk2.jdqd)
            }
            TaskMap::Axis { frame, axis } => {
                kinematics::axis(model, kin, frame, &axis, &mut ak);
                (ak.e, ak.j, ak.jdqd)
            }
        };
        let x = value - t.target;
        if ti == 0 {
            forced.primary_err = x.norm();
        }
        let a = leaf::attractor(&p.attractor, t.weight, &x);
        let jt = j.transpose();
        forced.m += (jt * j) * a.m;
        forced.f += jt * ((a.grad + sigma * jdqd - t.acceleration) * a.m);
        forced.v_target += jt * t.velocity;
    }
    forced
}

/// Stage 7: solve, energize, damp. The root quantities, and the implicitly damped next
/// velocity when speed control integrates its damping implicitly.
pub(super) fn root<const N: usize>(
    p: &FabricParams,
    geo: &Geometry<N>,
    forced: &Forced<N>,
    qd: &SVector<f64, N>,
    dt: f64,
) -> Result<(Root<N>, Option<SVector<f64, N>>), StepError> {
    let qd = *qd;
    let (m_g, f_g, fe_g) = (geo.m, geo.f, geo.fe);
    let chol_g = super::Chol::new(&m_g, p.eps).ok_or(StepError::SingularMetric)?;
    let chol_f = super::Chol::new(&forced.m, p.eps).ok_or(StepError::SingularMetric)?;
    let h_g = chol_g.solve(&f_g);
    let h_f = chol_f.solve(&forced.f);
    let qq = qd.dot(&qd);
    let alpha_g = -qd.dot(&(f_g - fe_g)) / (p.eps + qd.dot(&(m_g * qd)));
    let alpha_ex = -qd.dot(&(h_g * 2.0)) / (p.eps + 2.0 * qq);
    let alpha_fex = -qd.dot(&(h_f * 2.0)) / (p.eps + 2.0 * qq);
    let dmp = &p.damper;
    let eta = 0.5 * ((-dmp.eta_gain * qq - dmp.eta_offset).tanh() + 1.0);
    let a_ex = eta * alpha_ex + (1.0 - eta) * alpha_fex;
    let beta = 0.5
        * ((-dmp.alpha_b * (forced.primary_err - dmp.radius_shift)).tanh() + 1.0)
        * dmp.beta_close
        + dmp.beta_distant
        + (alpha_g - a_ex).max(0.0);
    let mut implicit = None;
    let qdd_raw = match p.forcing {
        ForcingType::SpeedControlled => {
            let vt = if forced.v_target.iter().any(|v| *v != 0.0) {
                chol_f.solve(&forced.v_target)
            } else {
                SVector::zeros()
            };
            let c = a_ex + beta;
            if p.implicit_damping && c > 0.0 && dt > 0.0 {
                implicit = Some((qd + (vt * c - h_f) * dt) / (1.0 + dt * c));
            }
            -h_f - (qd - vt) * c
        }
        ForcingType::PureGeometry => -h_g,
        ForcingType::ExecutionEnergy => -h_g - qd * alpha_ex,
        ForcingType::Forced => -h_f - qd * alpha_g,
        ForcingType::ForcedEnergized => -h_f - qd * alpha_fex,
    };
    let root = Root {
        m_g,
        f_g,
        fe_g,
        m_f: forced.m,
        f_f: forced.f,
        h_g,
        h_f,
        alpha_g,
        alpha_ex,
        alpha_fex,
        eta,
        a_ex,
        beta,
        qdd_raw,
    };
    Ok((root, implicit))
}

/// Stage 8: q̈ (the implicit step's where it is finite), the reference cut-off, and the
/// velocity command clamped to the limits.
pub(super) fn command<const N: usize>(
    p: &FabricParams,
    model: &Model<N>,
    state: &State<N>,
    root: &Root<N>,
    implicit: Option<SVector<f64, N>>,
    dt: f64,
) -> Result<Command<N>, StepError> {
    if !finite(&root.qdd_raw) {
        return Err(StepError::NonFiniteOutput);
    }
    let qd = state.qd;
    let mut qdd = match implicit {
        Some(v) if finite(&v) => (v - qd) / dt,
        _ => root.qdd_raw,
    };
    let mut cutoff = false;
    if p.reference_cutoff {
        let n = qdd.norm();
        if !(1e-6..=1e6).contains(&n) {
            qdd = SVector::zeros();
            cutoff = true;
        }
    }
    Ok(Command {
        qdd,
        velocity: clamp_velocity(model, &state.q, &(qd + qdd * dt), dt),
        cutoff,
    })
}
