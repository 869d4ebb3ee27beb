//! Forward kinematics, Jacobians and curvature terms on a preallocated [`Data`] workspace.
//!
//! Conventions: all vectors are in the world (root) frame. For a point `p` rigidly attached
//! to a frame, `J` is its 3×N position Jacobian (ṗ = J q̇) and `jdqd` is the curvature term
//! J̇q̇ = p̈ at q̈ = 0 (textbook sign). For a unit axis `e` fixed in a frame, `J` maps q̇ to ė.
//!
//! One [`forward`] pass propagates, frame by frame from the root, the pose, the spatial
//! velocity (ω, velocity of the frame origin) and the velocity-product ("bias")
//! acceleration (α, a at q̈ = 0). Point and axis quantities then follow in closed form.
//! Nothing here allocates: `Data` holds fixed-capacity arrays sized at compile time.

use crate::model::{FrameSpec, JointMotion, Model, MAX_FRAMES, MAX_SPHERES};
use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

/// Kinematic state of one frame, in the world frame.
#[derive(Debug, Clone, Copy)]
pub struct FrameState {
    /// Rotation from frame to world.
    pub rotation: Matrix3<f64>,
    /// Origin (m).
    pub position: Vector3<f64>,
    /// Angular velocity ω (rad/s).
    pub omega: Vector3<f64>,
    /// Velocity of the origin (m/s).
    pub velocity: Vector3<f64>,
    /// Angular bias acceleration at q̈ = 0 (rad/s²).
    pub alpha: Vector3<f64>,
    /// Bias acceleration of the origin at q̈ = 0 (m/s²).
    pub accel: Vector3<f64>,
}

impl Default for FrameState {
    fn default() -> Self {
        Self {
            rotation: Matrix3::identity(),
            position: Vector3::zeros(),
            omega: Vector3::zeros(),
            velocity: Vector3::zeros(),
            alpha: Vector3::zeros(),
            accel: Vector3::zeros(),
        }
    }
}

/// Position, Jacobian and curvature of a point.
#[derive(Debug, Clone, Copy)]
pub struct PointKin<const N: usize> {
    /// World position (m).
    pub p: Vector3<f64>,
    /// Position Jacobian ∂p/∂q (3×N).
    pub j: SMatrix<f64, 3, N>,
    /// J̇q̇ (m/s²).
    pub jdqd: Vector3<f64>,
}

impl<const N: usize> Default for PointKin<N> {
    fn default() -> Self {
        Self {
            p: Vector3::zeros(),
            j: SMatrix::zeros(),
            jdqd: Vector3::zeros(),
        }
    }
}

/// A unit axis fixed in a frame, its Jacobian and curvature.
#[derive(Debug, Clone, Copy)]
pub struct AxisKin<const N: usize> {
    /// World direction (unit).
    pub e: Vector3<f64>,
    /// ∂e/∂q (3×N).
    pub j: SMatrix<f64, 3, N>,
    /// J̇q̇ (1/s²).
    pub jdqd: Vector3<f64>,
}

impl<const N: usize> Default for AxisKin<N> {
    fn default() -> Self {
        Self {
            e: Vector3::zeros(),
            j: SMatrix::zeros(),
            jdqd: Vector3::zeros(),
        }
    }
}

/// The preallocated, mutable kinematics workspace for a [`Model`].
#[derive(Debug, Clone)]
pub struct Data<const N: usize> {
    /// Joint positions of the last [`forward`] call.
    pub q: SVector<f64, N>,
    /// Joint velocities of the last [`forward`] call.
    pub qd: SVector<f64, N>,
    frames: [FrameState; MAX_FRAMES],
    /// World axis of each DoF's joint.
    dof_axis: [Vector3<f64>; N],
    /// Whether each DoF is revolute (copied from the model).
    dof_revolute: [bool; N],
    /// The collision spheres: centre, Jacobian and J̇q̇ (valid after [`spheres`]).
    pub spheres: [PointKin<N>; MAX_SPHERES],
}

impl<const N: usize> Data<N> {
    /// A workspace for `model` (the only allocation-free constructor needed: everything is
    /// inline).
    pub fn new(model: &Model<N>) -> Self {
        Self {
            q: SVector::zeros(),
            qd: SVector::zeros(),
            frames: [FrameState::default(); MAX_FRAMES],
            dof_axis: [Vector3::zeros(); N],
            dof_revolute: std::array::from_fn(|k| model.is_revolute(k)),
            spheres: [PointKin::default(); MAX_SPHERES],
        }
    }

    /// The state of frame `f` (after [`forward`]).
    pub fn frame(&self, f: usize) -> &FrameState {
        &self.frames[f]
    }
    /// World position of frame `f`'s origin.
    pub fn frame_position(&self, f: usize) -> &Vector3<f64> {
        &self.frames[f].position
    }
    /// Rotation of frame `f` (columns: its axes in world).
    pub fn frame_rotation(&self, f: usize) -> &Matrix3<f64> {
        &self.frames[f].rotation
    }
}

/// Rotation by `angle` about the unit `axis` (Rodrigues).
#[inline]
fn axis_angle(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let (x, y, z) = (axis.x, axis.y, axis.z);
    let t = 1.0 - c;
    Matrix3::new(
        t * x * x + c,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        t * y * y + c,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        t * z * z + c,
    )
}

/// A frame's pose (rotation, origin) and its DoF with that DoF's world axis (none for a
/// fixed joint).
type FramePose = (Matrix3<f64>, Vector3<f64>, Option<(usize, Vector3<f64>)>);

/// The pose of a frame whose parent is at (`rot`, `pos`), and its DoF's world axis: the pose
/// step [`forward`] and [`placements`] share.
#[inline]
fn frame_pose<const N: usize>(
    spec: &FrameSpec,
    rot: &Matrix3<f64>,
    pos: &Vector3<f64>,
    q: &SVector<f64, N>,
) -> FramePose {
    let r_joint = rot * spec.origin_rotation;
    let position = pos + rot * spec.origin_translation;
    match spec.motion {
        JointMotion::Fixed => (r_joint, position, None),
        JointMotion::Revolute { dof, axis, .. } => (
            r_joint * axis_angle(&axis, q[dof]),
            position,
            Some((dof, r_joint * axis.into_inner())),
        ),
        JointMotion::Prismatic { dof, axis } => {
            let z = r_joint * axis.into_inner();
            (r_joint, position + z * q[dof], Some((dof, z)))
        }
    }
}

/// Computes every frame's pose, velocity and bias acceleration at (q, q̇).
pub fn forward<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &SVector<f64, N>,
    qd: &SVector<f64, N>,
) {
    data.q = *q;
    data.qd = *qd;
    for (i, spec) in model.frames().iter().enumerate() {
        let Some(parent) = spec.parent else {
            data.frames[i] = FrameState::default();
            continue;
        };
        let pf = data.frames[parent];
        let (rotation, position, axis) = frame_pose(spec, &pf.rotation, &pf.position, q);
        let mut st = pf;
        st.rotation = rotation;
        st.position = position;
        if let Some((dof, z)) = axis {
            data.dof_axis[dof] = z;
            if let JointMotion::Revolute { .. } = spec.motion {
                let zq = z * qd[dof];
                st.omega = pf.omega + zq;
                st.alpha = pf.alpha + pf.omega.cross(&zq);
            }
        }
        // Rigid transport of the parent's motion to the new origin.
        let r = st.position - pf.position;
        let w_r = pf.omega.cross(&r);
        st.velocity = pf.velocity + w_r;
        st.accel = pf.accel + pf.alpha.cross(&r) + pf.omega.cross(&w_r);
        if let JointMotion::Prismatic { dof, .. } = spec.motion {
            let zq = data.dof_axis[dof] * qd[dof];
            st.velocity += zq;
            st.accel += 2.0 * pf.omega.cross(&zq);
        }
        data.frames[i] = st;
    }
}

/// Every frame's pose at `q`, the robot at rest: what [`forward`] computes with q̇ = 0
/// (the same poses, bit for bit; velocities and bias accelerations zero), without the
/// velocity propagation. For callers that need only where the spheres are (the braking
/// governor checks two hundred configurations a tick).
pub fn placements<const N: usize>(model: &Model<N>, data: &mut Data<N>, q: &SVector<f64, N>) {
    data.q = *q;
    data.qd = SVector::zeros();
    for (i, spec) in model.frames().iter().enumerate() {
        let Some(parent) = spec.parent else {
            data.frames[i] = FrameState::default();
            continue;
        };
        let (p_rot, p_pos) = (data.frames[parent].rotation, data.frames[parent].position);
        let (rotation, position, axis) = frame_pose(spec, &p_rot, &p_pos, q);
        if let Some((dof, z)) = axis {
            data.dof_axis[dof] = z;
        }
        data.frames[i] = FrameState {
            rotation,
            position,
            ..FrameState::default()
        };
    }
}

/// Kinematics of the point fixed in frame `frame` at `p_local` (frame coordinates, m).
/// Requires a prior [`forward`].
pub fn point<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    frame: usize,
    p_local: &Vector3<f64>,
    out: &mut PointKin<N>,
) {
    let f = &data.frames[frame];
    let r = f.rotation * p_local;
    out.p = f.position + r;
    let w_r = f.omega.cross(&r);
    out.jdqd = f.accel + f.alpha.cross(&r) + f.omega.cross(&w_r);
    let mask = model.frames()[frame].dof_mask;
    for k in 0..N {
        let col = if mask & (1 << k) == 0 {
            Vector3::zeros()
        } else if data.dof_revolute[k] {
            let o = data.frames[model.joint_frame(k)].position;
            data.dof_axis[k].cross(&(out.p - o))
        } else {
            data.dof_axis[k]
        };
        out.j.set_column(k, &col);
    }
}

/// Kinematics of the unit axis `e_local` fixed in frame `frame`. Requires a prior
/// [`forward`].
pub fn axis<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    frame: usize,
    e_local: &Vector3<f64>,
    out: &mut AxisKin<N>,
) {
    let f = &data.frames[frame];
    out.e = f.rotation * e_local;
    out.jdqd = f.alpha.cross(&out.e) + f.omega.cross(&f.omega.cross(&out.e));
    let mask = model.frames()[frame].dof_mask;
    for k in 0..N {
        let col = if mask & (1 << k) != 0 && data.dof_revolute[k] {
            data.dof_axis[k].cross(&out.e)
        } else {
            Vector3::zeros()
        };
        out.j.set_column(k, &col);
    }
}

/// Centres, Jacobians and J̇q̇ of every collision sphere into `data.spheres`. Requires a
/// prior [`forward`].
pub fn spheres<const N: usize>(model: &Model<N>, data: &mut Data<N>) {
    for (i, s) in model.spheres().iter().enumerate() {
        let mut out = data.spheres[i];
        point(model, data, s.frame, &s.center, &mut out);
        data.spheres[i] = out;
    }
}

/// World velocity of a point from the recursion (v + ω × r), for checks against J q̇.
pub fn point_velocity<const N: usize>(
    data: &Data<N>,
    frame: usize,
    p_local: &Vector3<f64>,
) -> Vector3<f64> {
    let f = &data.frames[frame];
    f.velocity + f.omega.cross(&(f.rotation * p_local))
}
