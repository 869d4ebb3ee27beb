//! The geometric-fabrics step: robot state, goal and obstacles in, joint accelerations and
//! a limit-clamped velocity command out.
//!
//! Structure (numeric, after NVIDIA's batched fabrics): one kinematics pass computes every
//! sphere's centre, Jacobian and J̇q̇; each leaf then costs a few scalar operations in its
//! task space. All obstacle leaves of one robot sphere share that sphere's Jacobian, so
//! their metrics and forces are summed in the sphere's 3-D space and pulled back once
//! (Jᵀ A J, Jᵀ b). Self-collision pairs and joint limits are rank-1 / diagonal updates.
//! The root then sums, energizes and damps, with a Cholesky solve of each 9×9 metric.
//!
//! Nothing here allocates, locks or panics on bad data: capacities are compile-time
//! (`heapless`), non-finite inputs and singular metrics return a [`StepError`].

pub mod leaf;
pub mod obstacle;
pub mod params;

pub use obstacle::{Obstacle, Shape};
pub use params::{Attractor, Barrier, Damper, DistanceConvention, FabricParams, ForcingType};

use crate::kinematics::{self, AxisKin, Data, PointKin};
use crate::model::{JointMotion, Model, MAX_SPHERES};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Most obstacles one step accepts.
pub const MAX_OBSTACLES: usize = 32;
/// Most attractor tasks in one goal (position + up to three axes).
pub const MAX_ATTRACTORS: usize = 4;

/// The obstacle set of one step.
pub type Obstacles = heapless::Vec<Obstacle, MAX_OBSTACLES>;

/// Joint positions and velocities, in the model's DoF order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State<const N: usize> {
    /// Positions (m, rad).
    pub q: SVector<f64, N>,
    /// Velocities (m/s, rad/s).
    pub qd: SVector<f64, N>,
}

/// What an attractor drives toward its target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TaskMap {
    /// The world position of a point fixed in a frame (offset in frame coordinates).
    Point {
        /// Frame index.
        frame: usize,
        /// Offset in the frame (m).
        offset: Vector3<f64>,
    },
    /// p_child − p_parent (frame origins), as the reference's sub-goals with a parent link.
    Relative {
        /// Child frame.
        child: usize,
        /// Parent frame.
        parent: usize,
    },
    /// A unit axis of a frame (frame coordinates), driven toward a world direction.
    Axis {
        /// Frame index.
        frame: usize,
        /// Axis in the frame (unit).
        axis: Vector3<f64>,
    },
}

/// One attractor: x = map(q) − target, with the target's velocity and acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttractorTask {
    /// The task map.
    pub map: TaskMap,
    /// Target value (world frame).
    pub target: Vector3<f64>,
    /// Target velocity (moving goals).
    pub velocity: Vector3<f64>,
    /// Target acceleration (moving goals).
    pub acceleration: Vector3<f64>,
    /// Potential weight.
    pub weight: f64,
}

/// A goal: attractor tasks; the first is the primary one the damper measures.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Goal {
    /// The tasks, primary first.
    pub tasks: heapless::Vec<AttractorTask, MAX_ATTRACTORS>,
}

impl Goal {
    /// No attractor: the fabric only avoids and damps (the robot comes to rest).
    pub fn none() -> Self {
        Self::default()
    }

    /// An end-effector pose goal: the model's end-effector frame origin to `position`
    /// (world, m) and, if given, its orientation to `rotation` (frame-to-world) through
    /// attractors on its z and x axes.
    pub fn pose<const N: usize>(
        model: &Model<N>,
        params: &FabricParams,
        position: Vector3<f64>,
        rotation: Option<&Matrix3<f64>>,
    ) -> Self {
        let frame = model.ee_frame();
        let mut g = Self::none();
        let _ = g.tasks.push(AttractorTask {
            map: TaskMap::Point {
                frame,
                offset: Vector3::zeros(),
            },
            target: position,
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
            weight: params.position_weight,
        });
        if let Some(r) = rotation {
            for axis in [Vector3::z(), Vector3::x()] {
                let _ = g.tasks.push(AttractorTask {
                    map: TaskMap::Axis { frame, axis },
                    target: r * axis,
                    velocity: Vector3::zeros(),
                    acceleration: Vector3::zeros(),
                    weight: params.orientation_weight,
                });
            }
        }
        g
    }
}

/// Why a step produced no acceleration. The caller commands a safe deceleration
/// ([`decelerate`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum StepError {
    /// An input held NaN or ±∞ (names which).
    #[error("non-finite input: {0}")]
    NonFinite(&'static str),
    /// A goal task refers to a frame the model does not have.
    #[error("goal task refers to an unknown frame")]
    BadGoal,
    /// An obstacle has a negative size or a non-unit plane normal.
    #[error("invalid obstacle #{0}")]
    BadObstacle(usize),
    /// The metric was not positive definite (Cholesky failed).
    #[error("singular or indefinite metric")]
    SingularMetric,
    /// The result was not finite.
    #[error("non-finite acceleration")]
    NonFiniteOutput,
}

/// The output of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command<const N: usize> {
    /// Joint accelerations (after the reference cut-off, when enabled).
    pub qdd: SVector<f64, N>,
    /// q̇ + dt·q̈ clamped to the velocity limits and so that q + dt·v stays in limits.
    pub velocity: SVector<f64, N>,
    /// Whether the reference cut-off zeroed q̈.
    pub cutoff: bool,
}

/// Intermediate root quantities of the last step (for checks against the reference).
#[derive(Debug, Clone, Copy)]
pub struct Root<const N: usize> {
    /// Geometry metric (incl. base energy).
    pub m_g: SMatrix<f64, N, N>,
    /// Geometry force.
    pub f_g: SVector<f64, N>,
    /// Energy force of the geometry's Lagrangians.
    pub fe_g: SVector<f64, N>,
    /// Forced metric.
    pub m_f: SMatrix<f64, N, N>,
    /// Forced force.
    pub f_f: SVector<f64, N>,
    /// h_G = (M_G + εI)⁻¹ f_G.
    pub h_g: SVector<f64, N>,
    /// h_F = (M_F + εI)⁻¹ f_F.
    pub h_f: SVector<f64, N>,
    /// α_G.
    pub alpha_g: f64,
    /// α_ex.
    pub alpha_ex: f64,
    /// α_fex.
    pub alpha_fex: f64,
    /// η.
    pub eta: f64,
    /// a_ex.
    pub a_ex: f64,
    /// β.
    pub beta: f64,
    /// q̈ before the cut-off.
    pub qdd_raw: SVector<f64, N>,
}

impl<const N: usize> Default for Root<N> {
    fn default() -> Self {
        Self {
            m_g: SMatrix::zeros(),
            f_g: SVector::zeros(),
            fe_g: SVector::zeros(),
            m_f: SMatrix::zeros(),
            f_f: SVector::zeros(),
            h_g: SVector::zeros(),
            h_f: SVector::zeros(),
            alpha_g: 0.0,
            alpha_ex: 0.0,
            alpha_fex: 0.0,
            eta: 0.0,
            a_ex: 0.0,
            beta: 0.0,
            qdd_raw: SVector::zeros(),
        }
    }
}

/// Which leaf had the smallest clearance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LeafId {
    /// None evaluated.
    #[default]
    None,
    /// Robot sphere × obstacle.
    Obstacle {
        /// Sphere index.
        sphere: u16,
        /// Obstacle index.
        obstacle: u16,
    },
    /// Self-collision pair index.
    SelfPair(u16),
}

/// The preallocated fabrics workspace.
#[derive(Debug, Clone)]
pub struct FabricData<const N: usize> {
    /// Kinematics workspace.
    pub kin: Data<N>,
    /// Root quantities of the last step.
    pub root: Root<N>,
    /// Smallest metric clearance (m) between a robot sphere and an obstacle or another
    /// sphere of a self-collision pair, over all leaves evaluated in the last step.
    pub min_clearance: f64,
    /// The leaf with that clearance.
    pub min_leaf: LeafId,
    /// Number of collision / self-collision leaves that contributed in the last step.
    pub active_leaves: usize,
    acc: [SphereAcc; MAX_SPHERES],
}

#[derive(Debug, Clone, Copy)]
struct SphereAcc {
    a: Matrix3<f64>,
    b: Vector3<f64>,
    be: Vector3<f64>,
}

impl<const N: usize> FabricData<N> {
    /// A workspace for `model`.
    pub fn new(model: &Model<N>) -> Self {
        Self {
            kin: Data::new(model),
            root: Root::default(),
            min_clearance: f64::INFINITY,
            min_leaf: LeafId::None,
            active_leaves: 0,
            acc: [SphereAcc {
                a: Matrix3::zeros(),
                b: Vector3::zeros(),
                be: Vector3::zeros(),
            }; MAX_SPHERES],
        }
    }
}

/// The fabric: parameters fixed when the controller is built.
#[derive(Debug, Clone)]
pub struct Fabric {
    /// Parameters.
    pub params: FabricParams,
}

#[inline]
fn finite<const R: usize>(v: &SVector<f64, R>) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl Fabric {
    /// A fabric with validated parameters.
    pub fn new(params: FabricParams) -> Result<Self, String> {
        params.validate()?;
        Ok(Self { params })
    }

    /// One fabric step at `state`, integrating the velocity command over `dt` seconds.
    pub fn step<const N: usize>(
        &self,
        model: &Model<N>,
        data: &mut FabricData<N>,
        state: &State<N>,
        goal: &Goal,
        obstacles: &[Obstacle],
        dt: f64,
    ) -> Result<Command<N>, StepError> {
        let p = &self.params;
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

        let qd = state.qd;
        kinematics::forward(model, &mut data.kin, &state.q, &qd);
        kinematics::spheres(model, &mut data.kin);

        let sigma = p.curvature_sign;
        let mut m_g = SMatrix::<f64, N, N>::identity() * p.base_inertia;
        let mut f_g = SVector::<f64, N>::zeros();
        let mut fe_g = SVector::<f64, N>::zeros();
        data.min_clearance = f64::INFINITY;
        data.min_leaf = LeafId::None;
        data.active_leaves = 0;

        // Obstacle leaves, accumulated per robot sphere in its 3-D task space.
        let spheres = model.spheres();
        for (si, s) in spheres.iter().enumerate() {
            let kin = &data.kin.spheres[si];
            let mut acc = SphereAcc {
                a: Matrix3::zeros(),
                b: Vector3::zeros(),
                be: Vector3::zeros(),
            };
            let mut active = false;
            let mut pdot: Option<Vector3<f64>> = None;
            for (oi, o) in obstacles.iter().enumerate() {
                let d = o.shape.distance(&kin.p);
                let clearance = d.core - d.core_radius - s.radius;
                if clearance < data.min_clearance {
                    data.min_clearance = clearance;
                    data.min_leaf = LeafId::Obstacle {
                        sphere: si as u16,
                        obstacle: oi as u16,
                    };
                }
                let (x, scale) = match (p.distance, &o.shape) {
                    (_, Shape::Plane { .. }) => (clearance, 1.0),
                    (DistanceConvention::Normalized, _) if d.is_sphere => {
                        let sr = s.radius + d.core_radius;
                        (d.core / sr - 1.0, sr)
                    }
                    _ => (clearance, 1.0),
                };
                let barrier = if matches!(o.shape, Shape::Plane { .. }) {
                    &p.plane
                } else {
                    &p.collision
                };
                if x >= barrier.support {
                    continue;
                }
                let pd = *pdot.get_or_insert_with(|| kin.j * qd);
                let dd = pd - o.velocity;
                let g = d.normal / scale;
                let xd = g.dot(&dd);
                let curv =
                    (d.normal.dot(&(kin.jdqd - o.acceleration)) + d.curvature_term(&dd)) / scale;
                let e = leaf::barrier(barrier, x.max(p.x_floor), xd);
                if e.m == 0.0 && e.f == 0.0 && e.fe == 0.0 {
                    continue;
                }
                acc.a += (g * g.transpose()) * e.m;
                acc.b += g * (e.f + sigma * e.m * curv);
                acc.be += g * (e.fe + e.m * curv);
                active = true;
                data.active_leaves += 1;
            }
            if active {
                let aj = acc.a * kin.j;
                m_g += kin.j.transpose() * aj;
                f_g += kin.j.transpose() * acc.b;
                fe_g += kin.j.transpose() * acc.be;
            }
            data.acc[si] = acc;
        }

        // Self-collision leaves: rank-1 updates along (J_a − J_b)ᵀ g.
        let b = &p.self_collision;
        for (k, &(ia, ib)) in model.self_pairs().iter().enumerate() {
            let (sa, sb) = (&spheres[ia as usize], &spheres[ib as usize]);
            let (ka, kb) = (
                &data.kin.spheres[ia as usize],
                &data.kin.spheres[ib as usize],
            );
            let dvec = ka.p - kb.p;
            let rr = sa.radius + sb.radius;
            // Cheap reject on the squared distance before the square root.
            if p.distance == DistanceConvention::Plain && b.support.is_finite() {
                let reach = rr + b.support;
                if dvec.norm_squared() >= reach * reach {
                    continue;
                }
            }
            let dist = dvec.norm();
            let clearance = dist - rr;
            if clearance < data.min_clearance {
                data.min_clearance = clearance;
                data.min_leaf = LeafId::SelfPair(k as u16);
            }
            let (x, scale) = match p.distance {
                DistanceConvention::Normalized => (dist / rr - 1.0, rr),
                DistanceConvention::Plain => (clearance, 1.0),
            };
            if x >= b.support || dist == 0.0 {
                continue;
            }
            let n = dvec / dist;
            let g = n / scale;
            let dd = ka.j * qd - kb.j * qd;
            let xd = g.dot(&dd);
            let curv = (n.dot(&(ka.jdqd - kb.jdqd))
                + (dd.norm_squared() - n.dot(&dd).powi(2)) / dist)
                / scale;
            let e = leaf::barrier(b, x.max(p.x_floor), xd);
            if e.m == 0.0 && e.f == 0.0 && e.fe == 0.0 {
                continue;
            }
            let row: SVector<f64, N> = ka.j.transpose() * g - kb.j.transpose() * g;
            m_g.ger(e.m, &row, &row, 1.0);
            f_g += row * (e.f + sigma * e.m * curv);
            fe_g += row * (e.fe + e.m * curv);
            data.active_leaves += 1;
        }

        // Joint-limit leaves: x = q − q_min (J = +eᵢ) and x = q_max − q (J = −eᵢ).
        let lb = &p.limit;
        for i in 0..N {
            if let JointMotion::Revolute { limited: false, .. } =
                model.frames()[model.joint_frame(i)].motion
            {
                continue;
            }
            let lo = leaf::barrier(lb, (state.q[i] - model.lower()[i]).max(p.x_floor), qd[i]);
            let hi = leaf::barrier(lb, (model.upper()[i] - state.q[i]).max(p.x_floor), -qd[i]);
            m_g[(i, i)] += lo.m + hi.m;
            f_g[i] += lo.f - hi.f;
            fe_g[i] += lo.fe - hi.fe;
        }

        // Attractors (the forced part).
        let mut m_f = m_g;
        let mut f_f = f_g;
        let mut v_target = SVector::<f64, N>::zeros();
        let mut primary_err = 0.0;
        let mut pk = PointKin::<N>::default();
        let mut pk2 = PointKin::<N>::default();
        let mut ak = AxisKin::<N>::default();
        for (ti, t) in goal.tasks.iter().enumerate() {
            let (value, j, jdqd) = match t.map {
                TaskMap::Point { frame, offset } => {
                    kinematics::point(model, &data.kin, frame, &offset, &mut pk);
                    (pk.p, pk.j, pk.jdqd)
                }
                TaskMap::Relative { child, parent } => {
                    kinematics::point(model, &data.kin, child, &Vector3::zeros(), &mut pk);
                    kinematics::point(model, &data.kin, parent, &Vector3::zeros(), &mut pk2);
                    (pk.p - pk2.p, pk.j - pk2.j, pk.jdqd - pk2.jdqd)
                }
                TaskMap::Axis { frame, axis } => {
                    kinematics::axis(model, &data.kin, frame, &axis, &mut ak);
                    (ak.e, ak.j, ak.jdqd)
                }
            };
            let x = value - t.target;
            if ti == 0 {
                primary_err = x.norm();
            }
            let a = leaf::attractor(&p.attractor, t.weight, &x);
            let jt = j.transpose();
            m_f += (jt * j) * a.m;
            f_f += jt * ((a.grad + sigma * jdqd - t.acceleration) * a.m);
            v_target += jt * t.velocity;
        }

        // Root: solve, energize, damp.
        let eye = SMatrix::<f64, N, N>::identity() * p.eps;
        let chol_g = (m_g + eye).cholesky().ok_or(StepError::SingularMetric)?;
        let chol_f = (m_f + eye).cholesky().ok_or(StepError::SingularMetric)?;
        let h_g = chol_g.solve(&f_g);
        let h_f = chol_f.solve(&f_f);
        let qq = qd.dot(&qd);
        let alpha_g = -qd.dot(&(f_g - fe_g)) / (p.eps + qd.dot(&(m_g * qd)));
        let alpha_ex = -qd.dot(&(h_g * 2.0)) / (p.eps + 2.0 * qq);
        let alpha_fex = -qd.dot(&(h_f * 2.0)) / (p.eps + 2.0 * qq);
        let dmp = &p.damper;
        let eta = 0.5 * ((-dmp.eta_gain * qq - dmp.eta_offset).tanh() + 1.0);
        let a_ex = eta * alpha_ex + (1.0 - eta) * alpha_fex;
        let beta =
            0.5 * ((-dmp.alpha_b * (primary_err - dmp.radius_shift)).tanh() + 1.0) * dmp.beta_close
                + dmp.beta_distant
                + (alpha_g - a_ex).max(0.0);
        let qdd_raw = match p.forcing {
            ForcingType::SpeedControlled => {
                let vt = if v_target.iter().any(|v| *v != 0.0) {
                    chol_f.solve(&v_target)
                } else {
                    SVector::zeros()
                };
                -h_f - (qd - vt) * (a_ex + beta)
            }
            ForcingType::PureGeometry => -h_g,
            ForcingType::ExecutionEnergy => -h_g - qd * alpha_ex,
            ForcingType::Forced => -h_f - qd * alpha_g,
            ForcingType::ForcedEnergized => -h_f - qd * alpha_fex,
        };
        data.root = Root {
            m_g,
            f_g,
            fe_g,
            m_f,
            f_f,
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
        if !finite(&qdd_raw) {
            return Err(StepError::NonFiniteOutput);
        }
        let mut qdd = qdd_raw;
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
}

/// Clamps a velocity command to the velocity limits and so that q + dt·v stays within the
/// position limits.
pub fn clamp_velocity<const N: usize>(
    model: &Model<N>,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
    dt: f64,
) -> SVector<f64, N> {
    SVector::from_fn(|i, _| {
        let vmax = model.velocity_limit()[i];
        let mut vi = v[i].clamp(-vmax, vmax);
        if dt > 0.0 {
            let (lo, hi) = (
                (model.lower()[i] - q[i]) / dt,
                (model.upper()[i] - q[i]) / dt,
            );
            vi = vi.clamp(lo.min(0.0), hi.max(0.0));
        }
        vi
    })
}

/// A safe decelerating command: every joint's velocity ramps toward zero at its
/// acceleration limit over `dt`.
pub fn decelerate<const N: usize>(
    model: &Model<N>,
    qd: &SVector<f64, N>,
    dt: f64,
) -> SVector<f64, N> {
    SVector::from_fn(|i, _| {
        let v = if qd[i].is_finite() { qd[i] } else { 0.0 };
        let dv = model.acceleration_limit()[i] * dt.max(0.0);
        if v > dv {
            v - dv
        } else if v < -dv {
            v + dv
        } else {
            0.0
        }
    })
}
