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
//!
//! Why over 600 lines: the whole fabric step (leaves, root, integration) is still one unit here;
//! its split into named stages with a step report is planned (issue #16, crates by concern) once
//! #14's changes to it have landed.

// Index loops read like the formulas in the dense 9×9 kernels.
#![allow(clippy::needless_range_loop)]

pub mod leaf;
pub mod obstacle;
pub mod params;

pub use obstacle::{Obstacle, Shape};
pub use params::{Attractor, Barrier, Damper, DistanceConvention, FabricParams, ForcingType};

use crate::kinematics::{self, AxisKin, Data, PointKin};
use crate::model::{JointMotion, Model, MAX_SELF_PAIRS, MAX_SPHERES};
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
    /// How many of those were self-collision pairs.
    pub active_self_pairs: usize,
    ws: [SphereWs<N>; MAX_SPHERES],
}

/// Per-sphere scratch of one step: kinematics and the summed obstacle leaves in the
/// sphere's 3-D task space.
#[derive(Debug, Clone, Copy)]
struct SphereWs<const N: usize> {
    p: Vector3<f64>,
    pd: Vector3<f64>,
    jdqd: Vector3<f64>,
    /// Joints moving the sphere (bit k = DoF k).
    mask: u64,
    /// Columns 0..cols of J can be non-zero.
    cols: usize,
    has_j: bool,
    active: bool,
    /// Σ m g gᵀ, upper triangle (xx, xy, xz, yy, yz, zz).
    a: [f64; 6],
    b: Vector3<f64>,
    be: Vector3<f64>,
    /// The sphere's kinematics with J (valid when `has_j`).
    pk: PointKin<N>,
}

impl<const N: usize> SphereWs<N> {
    fn zero() -> Self {
        Self {
            p: Vector3::zeros(),
            pd: Vector3::zeros(),
            jdqd: Vector3::zeros(),
            mask: 0,
            cols: 0,
            has_j: false,
            active: false,
            a: [0.0; 6],
            b: Vector3::zeros(),
            be: Vector3::zeros(),
            pk: PointKin::default(),
        }
    }

    /// Fills `pk` (J) on first use.
    #[inline]
    fn ensure_j(&mut self, model: &Model<N>, kin: &Data<N>, s: &crate::model::SphereSpec) {
        if !self.has_j {
            kinematics::point(model, kin, s.frame, &s.center, &mut self.pk);
            self.has_j = true;
        }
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

impl<const N: usize> SphereWs<N> {
    /// Adds one barrier leaf with task gradient `g` (3-D) to the sphere's sums; whether it
    /// contributed anything.
    #[inline]
    fn add_leaf(
        &mut self,
        barrier: &Barrier,
        p: &FabricParams,
        g: &Vector3<f64>,
        x: f64,
        xd: f64,
        curv: f64,
    ) -> bool {
        let e = leaf::barrier(barrier, x.max(p.x_floor), xd);
        if e.m == 0.0 && e.f == 0.0 && e.fe == 0.0 {
            return false;
        }
        let a = &mut self.a;
        a[0] += e.m * g.x * g.x;
        a[1] += e.m * g.x * g.y;
        a[2] += e.m * g.x * g.z;
        a[3] += e.m * g.y * g.y;
        a[4] += e.m * g.y * g.z;
        a[5] += e.m * g.z * g.z;
        self.b += g * (e.f + p.curvature_sign * e.m * curv);
        self.be += g * (e.fe + e.m * curv);
        self.active = true;
        true
    }
}

/// All DoF bits.
#[inline]
const fn full_mask<const N: usize>() -> u64 {
    if N >= 64 {
        u64::MAX
    } else {
        (1u64 << N) - 1
    }
}

/// Adds Jᵀ A J (upper triangle only), Jᵀ b and Jᵀ b_e of one sphere, over the columns
/// that can be non-zero.
#[inline]
fn pull_back_sphere<const N: usize>(
    ws: &SphereWs<N>,
    m: &mut SMatrix<f64, N, N>,
    f: &mut SVector<f64, N>,
    fe: &mut SVector<f64, N>,
) {
    let [a00, a01, a02, a11, a12, a22] = ws.a;
    let cols = ws.cols.min(N);
    let jc: &[[f64; 3]; N] = &ws.pk.j.data.0;
    let mm: &mut [[f64; N]; N] = &mut m.data.0;
    let mut aj = [[0.0f64; 3]; N];
    for c in 0..cols {
        let j = jc[c];
        aj[c] = [
            a00 * j[0] + a01 * j[1] + a02 * j[2],
            a01 * j[0] + a11 * j[1] + a12 * j[2],
            a02 * j[0] + a12 * j[1] + a22 * j[2],
        ];
        f[c] += j[0] * ws.b.x + j[1] * ws.b.y + j[2] * ws.b.z;
        fe[c] += j[0] * ws.be.x + j[1] * ws.be.y + j[2] * ws.be.z;
    }
    for c in 0..cols {
        let ajc = aj[c];
        let col = &mut mm[c];
        for r in 0..=c {
            let jr = jc[r];
            col[r] += jr[0] * ajc[0] + jr[1] * ajc[1] + jr[2] * ajc[2];
        }
    }
}

/// Copies the upper triangle onto the lower one.
#[inline]
fn symmetrize_from_upper<const N: usize>(m: &mut SMatrix<f64, N, N>) {
    for c in 0..N {
        for r in c + 1..N {
            m[(r, c)] = m[(c, r)];
        }
    }
}

/// Cholesky factor U (upper, Uᵀ U = M + εI) of a symmetric matrix, read from its upper
/// triangle. Stored by columns: `u[j][k]` = U(k, j), k ≤ j.
#[derive(Debug, Clone, Copy)]
struct Chol<const N: usize> {
    u: [[f64; N]; N],
    inv_diag: [f64; N],
}

impl<const N: usize> Chol<N> {
    /// None when M + εI is not positive definite (or holds NaN).
    #[inline]
    fn new(m: &SMatrix<f64, N, N>, eps: f64) -> Option<Self> {
        let mm: &[[f64; N]; N] = &m.data.0;
        let mut u = [[0.0f64; N]; N];
        let mut inv_diag = [0.0f64; N];
        for j in 0..N {
            let uj = u[j];
            let mut d = mm[j][j] + eps;
            for k in 0..j {
                d -= uj[k] * uj[k];
            }
            if !(d > 0.0 && d.is_finite()) {
                return None;
            }
            let ujj = d.sqrt();
            let inv = 1.0 / ujj;
            u[j][j] = ujj;
            inv_diag[j] = inv;
            for i in j + 1..N {
                let mut s = mm[i][j];
                let ui = &u[i];
                for k in 0..j {
                    s -= uj[k] * ui[k];
                }
                u[i][j] = s * inv;
            }
        }
        Some(Self { u, inv_diag })
    }

    /// (M + εI)⁻¹ v.
    #[inline]
    fn solve(&self, v: &SVector<f64, N>) -> SVector<f64, N> {
        let u = &self.u;
        let mut y = [0.0f64; N];
        for j in 0..N {
            let uj = &u[j];
            let mut s = v[j];
            for k in 0..j {
                s -= uj[k] * y[k];
            }
            y[j] = s * self.inv_diag[j];
        }
        for j in (0..N).rev() {
            let xj = y[j] * self.inv_diag[j];
            y[j] = xj;
            let uj = &u[j];
            for k in 0..j {
                y[k] -= uj[k] * xj;
            }
        }
        SVector::from(y)
    }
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
            active_self_pairs: 0,
            ws: [SphereWs::zero(); MAX_SPHERES],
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

        let sigma = p.curvature_sign;
        let mut m_g = SMatrix::<f64, N, N>::identity() * p.base_inertia;
        let mut f_g = SVector::<f64, N>::zeros();
        let mut fe_g = SVector::<f64, N>::zeros();
        let mut min_clearance = f64::INFINITY;
        let mut min_leaf = LeafId::None;
        let mut active_leaves = 0;

        // Every sphere's centre, velocity and J̇q̇ from its frame's motion (J is computed
        // only for spheres that end up with an active leaf).
        let spheres = model.spheres();
        let frames = model.frames();
        for (si, s) in spheres.iter().enumerate() {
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

        // Sphere obstacles (the common case) in structure-of-arrays form so the distance
        // pass over them vectorizes; other shapes (and spheres beyond the capacity) take
        // the general path.
        let mut soa = SphereSoa::default();
        let mut others = false;
        for (oi, o) in obstacles.iter().enumerate() {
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
        let ns = soa.n;

        // Obstacle leaves, accumulated per robot sphere in its 3-D task space.
        for (si, s) in spheres.iter().enumerate() {
            let ws = &mut data.ws[si];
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
            for k in 0..ns {
                let (n, radius) = (dist[k], soa.r[k]);
                let clearance = n - radius - s.radius;
                if clearance < min_clearance {
                    min_clearance = clearance;
                    min_leaf = LeafId::Obstacle {
                        sphere: si as u16,
                        obstacle: soa.idx[k],
                    };
                }
                let (x, inv_scale) = match p.distance {
                    DistanceConvention::Normalized => {
                        let inv = 1.0 / (s.radius + radius);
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
                    active_leaves += 1;
                }
            }
            if others {
                for (oi, o) in obstacles.iter().enumerate() {
                    if oi < MAX_OBSTACLES && matches!(o.shape, Shape::Sphere { .. }) {
                        continue;
                    }
                    let barrier = if matches!(o.shape, Shape::Plane { .. }) {
                        &p.plane
                    } else {
                        &p.collision
                    };
                    let d = o.shape.distance(&ws.p);
                    let clearance = d.core - d.core_radius - s.radius;
                    if clearance < min_clearance {
                        min_clearance = clearance;
                        min_leaf = LeafId::Obstacle {
                            sphere: si as u16,
                            obstacle: oi as u16,
                        };
                    }
                    let (x, inv_scale) = match p.distance {
                        DistanceConvention::Normalized if d.is_sphere => {
                            let inv = 1.0 / (s.radius + d.core_radius);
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
                    let curv = (d.normal.dot(&(ws.jdqd - o.acceleration)) + d.curvature_term(&dd))
                        * inv_scale;
                    if ws.add_leaf(barrier, p, &g, x, xd, curv) {
                        active_leaves += 1;
                    }
                }
            }
            if ws.active {
                ws.ensure_j(model, &data.kin, s);
                pull_back_sphere(ws, &mut m_g, &mut f_g, &mut fe_g);
            }
        }

        let active_obstacle = active_leaves;
        // Self-collision leaves: rank-1 updates along (J_a − J_b)ᵀ g. Joints moving both
        // spheres rigidly contribute exactly nothing to a distance's Jacobian (prismatic:
        // equal columns; revolute: z × (p_a − p_b) ⊥ g), so only the joints that move
        // one sphere of the pair but not the other are touched.
        // Pass 1 culls on the squared distance (no square roots, no dependency between
        // pairs); culled pairs have clearance ≥ `cull_floor`, so they only matter for the
        // reported minimum when nothing nearer was seen (pass 3).
        let b = &p.self_collision;
        let pairs = model.self_pairs();
        let mut live = [0u16; MAX_SELF_PAIRS];
        let mut n_live = 0;
        let mut culled = false;
        for (k, &(ia, ib)) in pairs.iter().enumerate().take(MAX_SELF_PAIRS) {
            let (ia, ib) = (ia as usize, ib as usize);
            let dvec = data.ws[ia].p - data.ws[ib].p;
            let rr = spheres[ia].radius + spheres[ib].radius;
            let reach = match p.distance {
                DistanceConvention::Plain => rr + b.support,
                DistanceConvention::Normalized => rr * (1.0 + b.support),
            };
            if dvec.norm_squared() >= reach * reach {
                culled = true;
            } else {
                live[n_live] = k as u16;
                n_live += 1;
            }
        }
        let cull_floor = match p.distance {
            DistanceConvention::Plain => b.support,
            DistanceConvention::Normalized => 0.0,
        };
        for &k in &live[..n_live] {
            let k = k as usize;
            let (ia, ib) = (pairs[k].0 as usize, pairs[k].1 as usize);
            let (sa, sb) = (&spheres[ia], &spheres[ib]);
            let dvec = data.ws[ia].p - data.ws[ib].p;
            let rr = sa.radius + sb.radius;
            let dist = dvec.norm();
            let clearance = dist - rr;
            if clearance < min_clearance {
                min_clearance = clearance;
                min_leaf = LeafId::SelfPair(k as u16);
            }
            let (x, inv_scale) = match p.distance {
                DistanceConvention::Normalized => {
                    let inv = 1.0 / rr;
                    (dist * inv - 1.0, inv)
                }
                DistanceConvention::Plain => (clearance, 1.0),
            };
            if x >= b.support || dist == 0.0 {
                continue;
            }
            let inv_dist = 1.0 / dist;
            let n = dvec * inv_dist;
            let g = n * inv_scale;
            let dd = data.ws[ia].pd - data.ws[ib].pd;
            let xd = g.dot(&dd);
            let n_dd = n.dot(&dd);
            let curv = (n.dot(&(data.ws[ia].jdqd - data.ws[ib].jdqd))
                + (dd.norm_squared() - n_dd * n_dd) * inv_dist)
                * inv_scale;
            let e = leaf::barrier(b, x.max(p.x_floor), xd);
            if e.m == 0.0 && e.f == 0.0 && e.fe == 0.0 {
                continue;
            }
            let (ma, mb) = (data.ws[ia].mask, data.ws[ib].mask);
            let (only_a, only_b) = (ma & !mb, mb & !ma);
            if only_a != 0 {
                data.ws[ia].ensure_j(model, &data.kin, sa);
            }
            if only_b != 0 {
                data.ws[ib].ensure_j(model, &data.kin, sb);
            }
            // The row's non-zero entries, in ascending joint order.
            let mut idx = [0usize; N];
            let mut val = [0.0f64; N];
            let mut cnt = 0;
            let mut bits = (only_a | only_b) & full_mask::<N>();
            while bits != 0 {
                let c = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let v = if only_a & (1 << c) != 0 {
                    g.dot(&data.ws[ia].pk.j.column(c))
                } else {
                    -g.dot(&data.ws[ib].pk.j.column(c))
                };
                idx[cnt] = c;
                val[cnt] = v;
                cnt += 1;
            }
            let (cf, cfe) = (e.f + sigma * e.m * curv, e.fe + e.m * curv);
            let mm: &mut [[f64; N]; N] = &mut m_g.data.0;
            for i in 0..cnt {
                let (ri, vi) = (idx[i], val[i]);
                let mi = e.m * vi;
                for jx in i..cnt {
                    mm[idx[jx]][ri] += mi * val[jx];
                }
                f_g[ri] += vi * cf;
                fe_g[ri] += vi * cfe;
            }
            active_leaves += 1;
        }
        if culled && min_clearance > cull_floor {
            for (k, &(ia, ib)) in pairs.iter().enumerate() {
                let (ia, ib) = (ia as usize, ib as usize);
                let c = (data.ws[ia].p - data.ws[ib].p).norm()
                    - spheres[ia].radius
                    - spheres[ib].radius;
                if c < min_clearance {
                    min_clearance = c;
                    min_leaf = LeafId::SelfPair(k as u16);
                }
            }
        }
        data.min_clearance = min_clearance;
        data.min_leaf = min_leaf;
        data.active_self_pairs = active_leaves - active_obstacle;
        data.active_leaves = active_leaves;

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
        symmetrize_from_upper(&mut m_g);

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
        let chol_g = Chol::new(&m_g, p.eps).ok_or(StepError::SingularMetric)?;
        let chol_f = Chol::new(&m_f, p.eps).ok_or(StepError::SingularMetric)?;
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
        let mut implicit = None;
        let qdd_raw = match p.forcing {
            ForcingType::SpeedControlled => {
                let vt = if v_target.iter().any(|v| *v != 0.0) {
                    chol_f.solve(&v_target)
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
        let mut qdd = match implicit {
            Some(v) if finite(&v) => (v - qd) / dt,
            _ => qdd_raw,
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
