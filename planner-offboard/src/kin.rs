//! The kinematic quantities the grasp NLP needs, behind a small trait.
//!
//! [`Kinematics`] is what the NLP asks of a robot model: after [`Kinematics::update`] at a
//! configuration, the world position of a frame origin with its 3×9 Jacobian and the world
//! direction of a frame-fixed axis with its 3×9 Jacobian. The planner runs on the adapter
//! over the controller crate's `Model`/`Data` (see [`crate::controller_kin`]); the tests
//! and the benchmark recompute answers with an independent implementation, rgf-testkit's
//! `ChainModel` (a serial chain built directly from URDF text).

use nalgebra::{Matrix3, SMatrix, Vector3};

/// Number of degrees of freedom of the planned robot (Dingo base x, y, yaw + Gen3 Lite arm).
pub const NQ: usize = 9;
/// Joint configuration.
pub type Config = [f64; NQ];
/// 3×9 Jacobian.
pub type Jac3 = SMatrix<f64, 3, NQ>;

/// What the NLP needs from a kinematic model.
pub trait Kinematics {
    /// Index of the named frame (URDF link), if it exists.
    fn frame_index(&self, name: &str) -> Option<usize>;
    /// Lower position limits in planner joint order.
    fn lower(&self) -> Config;
    /// Upper position limits in planner joint order.
    fn upper(&self) -> Config;
    /// Evaluates all frame poses at `q`; later queries refer to this configuration.
    fn update(&mut self, q: &Config);
    /// World position of `frame`'s origin and its position Jacobian.
    fn point(&mut self, frame: usize, p: &mut Vector3<f64>, j: &mut Jac3);
    /// World direction of the frame-fixed unit axis `e_local` and its Jacobian.
    fn axis(&mut self, frame: usize, e_local: &Vector3<f64>, e: &mut Vector3<f64>, j: &mut Jac3);
    /// World rotation of `frame`.
    fn rotation(&self, frame: usize) -> Matrix3<f64>;
    /// World rotation axes of the joints moving `frame` (column j = ω of joint j per unit
    /// q̇_j; zero for prismatic joints and joints not on the frame's chain). Default: recovered
    /// from the axis Jacobians, ω = ½ Σ_k e_k × (ω × e_k) over the frame's three axes.
    fn joint_axes(&mut self, frame: usize, w: &mut Jac3) {
        w.fill(0.0);
        let (mut e, mut je) = (Vector3::zeros(), Jac3::zeros());
        for k in 0..3 {
            let mut ek = Vector3::zeros();
            ek[k] = 1.0;
            self.axis(frame, &ek, &mut e, &mut je);
            for j in 0..NQ {
                let c: Vector3<f64> = je.column(j).into_owned();
                let v = e.cross(&c) * 0.5;
                let mut col = w.column_mut(j);
                col += v;
            }
        }
    }
}

/// Planner joint order, the same as `deploy/dinova/robot.toml`.
pub const JOINTS: [&str; NQ] = [
    "base_x", "base_y", "base_yaw", "joint_1", "joint_2", "joint_3", "joint_4", "joint_5",
    "joint_6",
];

/// Errors building the planner's kinematics from a robot model (the model's own errors,
/// `rgf_controller::model::ModelError`, carried as text).
#[derive(Debug, thiserror::Error)]
pub enum KinError {
    /// Controller model failed to load.
    #[error("robot model: {0}")]
    Controller(String),
}

/// The project's robot model text (deploy/dinova), embedded as the default.
pub const DINOVA_URDF: &str = include_str!("../../deploy/dinova/dingo_kinova.urdf");
