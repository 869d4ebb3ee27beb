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
//! The step itself is a pipeline of named stages in `fabrics/step.rs` (inputs checked,
//! sphere motion, obstacle, self-collision and joint-limit leaves, forcing, root, command);
//! this module holds the types and the numeric kernels they share.

// Index loops read like the formulas in the dense 9×9 kernels.
#![allow(clippy::needless_range_loop)]

pub mod leaf;
pub mod obstacle;
pub mod params;
mod self_collision;
mod step;
pub mod touch;

pub use obstacle::{Obstacle, Shape};
pub use params::{Attractor, Barrier, Damper, DistanceConvention, FabricParams, ForcingType};
pub use touch::{Touch, Touchable, MAX_TOUCH_RADIUS_M};

use crate::kinematics::{self, Data, PointKin};
use crate::model::{Model, MAX_SPHERES};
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
    /// Obstacles the hand may touch (the goal is at them; [`touch`]).
    pub touch: Touchable,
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

/// What one step found, beside its command: the nearest leaf and how many leaves acted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// Smallest metric clearance (m) between a robot sphere and an obstacle or another
    /// sphere of a self-collision pair, over all leaves evaluated in the step.
    pub min_clearance: f64,
    /// The leaf with that clearance.
    pub min_leaf: LeafId,
    /// Number of collision / self-collision leaves that contributed.
    pub active_leaves: usize,
    /// How many of those were self-collision pairs.
    pub active_self_pairs: usize,
}

impl Default for StepReport {
    fn default() -> Self {
        Self {
            min_clearance: f64::INFINITY,
            min_leaf: LeafId::None,
            active_leaves: 0,
            active_self_pairs: 0,
        }
    }
}

/// The preallocated fabrics workspace.
#[derive(Debug, Clone)]
pub struct FabricData<const N: usize> {
    /// Kinematics workspace.
    pub kin: Data<N>,
    /// Root quantities of the last step.
    pub root: Root<N>,
    /// What the last step found.
    pub report: StepReport,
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
            report: StepReport::default(),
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
    /// A fabric with validated parameters (the error: every bad one, one per line).
    pub fn new(params: FabricParams) -> Result<Self, String> {
        params.validate().map_err(|e| e.to_string())?;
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
        step::check_inputs(model, state, goal, obstacles, dt)?;
        kinematics::forward(model, &mut data.kin, &state.q, &state.qd);
        step::sphere_motion(model, data);
        let mut geo = step::Geometry::new(p.base_inertia);
        let mut report = StepReport::default();
        step::obstacle_leaves(p, model, data, obstacles, goal.touch, &mut geo, &mut report);
        self_collision::self_collision_leaves(p, model, data, &mut geo, &mut report);
        data.report = report;
        step::joint_limit_leaves(p, model, state, &mut geo);
        symmetrize_from_upper(&mut geo.m);
        let forced = step::forcing(p, model, &data.kin, goal, &geo);
        let (root, implicit) = step::root(p, &geo, &forced, &state.qd, dt)?;
        data.root = root;
        step::command(p, model, state, &data.root, implicit, dt)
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
