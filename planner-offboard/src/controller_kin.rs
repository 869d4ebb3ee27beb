//! [`Kinematics`] on the controller crate's model, so planner and controller agree on the robot.

use crate::kin::{Config, Jac3, KinError, Kinematics, JOINTS, NQ};
use nalgebra::{Matrix3, SVector, Vector3};
use rgf_controller::config::RobotConfig;
use rgf_controller::kinematics::{self, AxisKin, Data, PointKin};
use rgf_controller::model::Model;
use std::path::Path;

/// The project's robot config and URDF (deploy/dinova), embedded as the default model.
const DINOVA_TOML: &str = include_str!("../../deploy/dinova/robot.toml");

/// The controller's `Model<9>`/`Data<9>` behind the planner's kinematics trait.
#[derive(Debug, Clone)]
pub struct ControllerKin {
    model: Model<NQ>,
    data: Data<NQ>,
    pk: PointKin<NQ>,
    ak: AxisKin<NQ>,
}

impl ControllerKin {
    /// Wraps a model; its DoF order must be the planner's (base_x, base_y, base_yaw, joint_1..6).
    pub fn new(model: Model<NQ>) -> Result<Self, KinError> {
        for (k, name) in model.joint_names().iter().enumerate() {
            if name != JOINTS[k] {
                return Err(KinError::Controller(format!(
                    "DoF {k} is `{name}`, the planner expects `{}`",
                    JOINTS[k]
                )));
            }
        }
        let data = Data::new(&model);
        Ok(Self {
            model,
            data,
            pk: PointKin::default(),
            ak: AxisKin::default(),
        })
    }

    /// Loads `robot.toml` (and the URDF it names).
    pub fn load(path: &Path) -> Result<Self, KinError> {
        Self::new(Model::load(path).map_err(|e| KinError::Controller(e.to_string()))?)
    }

    /// The embedded deploy/dinova model.
    pub fn dinova() -> Result<Self, KinError> {
        let cfg = RobotConfig::from_toml_str(DINOVA_TOML, "deploy/dinova/robot.toml")
            .map_err(|e| KinError::Controller(e.to_string()))?;
        let m = Model::from_urdf_str(
            crate::kin::DINOVA_URDF,
            "deploy/dinova/dingo_kinova.urdf",
            &cfg,
            "deploy/dinova/robot.toml",
        )
        .map_err(|e| KinError::Controller(e.to_string()))?;
        Self::new(m)
    }

    /// The controller model.
    pub fn model(&self) -> &Model<NQ> {
        &self.model
    }
}

impl Kinematics for ControllerKin {
    fn frame_index(&self, name: &str) -> Option<usize> {
        self.model.frame_index(name)
    }
    fn lower(&self) -> Config {
        (*self.model.lower()).into()
    }
    fn upper(&self) -> Config {
        (*self.model.upper()).into()
    }
    fn update(&mut self, q: &Config) {
        let q = SVector::<f64, NQ>::from(*q);
        kinematics::forward(&self.model, &mut self.data, &q, &SVector::zeros());
    }
    fn point(&mut self, frame: usize, p: &mut Vector3<f64>, j: &mut Jac3) {
        kinematics::point(
            &self.model,
            &self.data,
            frame,
            &Vector3::zeros(),
            &mut self.pk,
        );
        *p = self.pk.p;
        *j = self.pk.j;
    }
    fn axis(&mut self, frame: usize, e_local: &Vector3<f64>, e: &mut Vector3<f64>, j: &mut Jac3) {
        kinematics::axis(&self.model, &self.data, frame, e_local, &mut self.ak);
        *e = self.ak.e;
        *j = self.ak.j;
    }
    fn rotation(&self, frame: usize) -> Matrix3<f64> {
        *self.data.frame_rotation(frame)
    }
}
