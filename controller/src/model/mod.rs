//! The immutable robot [`Model`]: built once from a URDF and a [`RobotConfig`], then shared
//! read-only by the kinematics, the fabrics controller and the grasp planner.
//!
//! Frames: every frame is a URDF link frame expressed relative to its parent link through
//! the joint's constant origin transform and the joint motion. Only links on a chain from
//! the root to a used link (the end effector, sphere links, self-collision links, extra
//! frames) are kept, in parent-before-child order, so one forward pass computes them all.
//! The types and accessors are here; building a model from the URDF is in `builder`.

use crate::config::{read_text, ConfigError, RobotConfig};
use nalgebra::{Matrix3, SVector, Unit, Vector3};
use std::path::Path;

mod builder;
use builder::Builder;

/// Most frames a model may hold.
pub const MAX_FRAMES: usize = 48;
/// Most collision spheres a model may hold (the Dingo + Gen3 Lite uses 31).
pub const MAX_SPHERES: usize = 64;
/// Most self-collision sphere pairs (the Dingo + Gen3 Lite's 14 link pairs expand to 246).
pub const MAX_SELF_PAIRS: usize = 256;

/// How a frame moves relative to its parent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointMotion {
    /// Rigidly attached.
    Fixed,
    /// Rotation by `q[dof]` rad about `axis` (unit, in the joint frame). `limited` is false
    /// for URDF `continuous` joints.
    Revolute {
        /// DoF index.
        dof: usize,
        /// Unit axis in the joint frame.
        axis: Unit<Vector3<f64>>,
        /// Whether position limits apply.
        limited: bool,
    },
    /// Translation by `q[dof]` m along `axis` (unit, in the joint frame).
    Prismatic {
        /// DoF index.
        dof: usize,
        /// Unit axis in the joint frame.
        axis: Unit<Vector3<f64>>,
    },
}

/// One frame of the kinematic tree.
#[derive(Debug, Clone)]
pub struct FrameSpec {
    /// Link name.
    pub name: String,
    /// Parent frame index; `None` for the root.
    pub parent: Option<usize>,
    /// Name of the URDF joint from the parent ("" for the root).
    pub joint_name: String,
    /// Constant rotation of the joint origin relative to the parent frame.
    pub origin_rotation: Matrix3<f64>,
    /// Constant translation of the joint origin in the parent frame (m).
    pub origin_translation: Vector3<f64>,
    /// The joint's motion.
    pub motion: JointMotion,
    /// Bit k is set when DoF k moves this frame (an ancestor joint or its own).
    pub dof_mask: u64,
}

/// A collision sphere fixed to a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SphereSpec {
    /// Frame index.
    pub frame: usize,
    /// Centre in the frame (m).
    pub center: Vector3<f64>,
    /// Radius (m).
    pub radius: f64,
}

/// Errors while building a model. Each names the file and the field that broke it.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// Several bad values (limits, spheres), each its own error, one per line.
    #[error("{}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("\n"))]
    Several(Vec<ModelError>),
    /// The config file could not be read or parsed.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The URDF did not parse.
    #[error("{file}: URDF does not parse: {message}")]
    Urdf {
        /// URDF file.
        file: String,
        /// Parser message.
        message: String,
    },
    /// A named link does not exist.
    #[error("{file}: {field}: no link named \"{name}\" in the URDF")]
    MissingLink {
        /// Config file.
        file: String,
        /// Field path.
        field: String,
        /// Link name.
        name: String,
    },
    /// A named joint does not exist.
    #[error("{file}: {field}: no joint named \"{name}\" in the URDF")]
    MissingJoint {
        /// Config file.
        file: String,
        /// Field path.
        field: String,
        /// Joint name.
        name: String,
    },
    /// The config lists a different number of DoF than the model was compiled for.
    #[error(
        "{file}: model.joints has {found} joints, this controller is compiled for {expected} DoF"
    )]
    DofCount {
        /// Config file.
        file: String,
        /// Compiled N.
        expected: usize,
        /// Listed.
        found: usize,
    },
    /// A value is invalid (non-finite, non-positive, lower ≥ upper, ...).
    #[error("{file}: {field}: {message}")]
    Invalid {
        /// File.
        file: String,
        /// Field path.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// More items than the compiled capacity.
    #[error("{file}: {field}: {found} exceed the compiled capacity of {capacity}")]
    Capacity {
        /// File.
        file: String,
        /// Field path.
        field: String,
        /// Count requested.
        found: usize,
        /// Capacity.
        capacity: usize,
    },
    /// The chain to a used link passes a movable joint not listed in `model.joints`, or a
    /// listed joint lies on no used chain.
    #[error("{file}: {field}: {message}")]
    Chain {
        /// File.
        file: String,
        /// Field path.
        field: String,
        /// What is wrong.
        message: String,
    },
}

impl ModelError {
    /// `errors` (at least one) as one error: a lone error as itself, several as
    /// [`ModelError::Several`].
    pub(crate) fn all(mut errors: Vec<ModelError>) -> Self {
        if errors.len() == 1 {
            errors.remove(0)
        } else {
            ModelError::Several(errors)
        }
    }

    /// Every error this one holds, as configuration errors naming their file and field.
    pub fn into_config_errors(self) -> Vec<ConfigError> {
        match self {
            ModelError::Several(v) => v.into_iter().flat_map(Self::into_config_errors).collect(),
            e => vec![e.into()],
        }
    }
}

impl From<ModelError> for ConfigError {
    /// A model error as the configuration error of the file and field it names (of
    /// [`ModelError::Several`], the first; [`ModelError::into_config_errors`] gives all).
    fn from(e: ModelError) -> Self {
        let invalid = |file: String, field: String, reason: String| ConfigError::Invalid {
            file,
            field,
            reason,
        };
        match e {
            // Built only with two or more (a lone error is returned as itself).
            ModelError::Several(v) => match v.into_iter().next() {
                Some(first) => first.into(),
                None => invalid("robot.toml".into(), "model".into(), "invalid".into()),
            },
            ModelError::Config(e) => e,
            ModelError::Urdf { file, message } => ConfigError::Parse {
                file,
                field: None,
                message: format!("URDF does not parse: {message}"),
            },
            ModelError::MissingLink { file, field, name } => {
                invalid(file, field, format!("no link named \"{name}\" in the URDF"))
            }
            ModelError::MissingJoint { file, field, name } => invalid(
                file,
                field,
                format!("no joint named \"{name}\" in the URDF"),
            ),
            ModelError::DofCount {
                file,
                expected,
                found,
            } => invalid(
                file,
                "model.joints".into(),
                format!("has {found} joints, this controller is compiled for {expected} DoF"),
            ),
            ModelError::Invalid {
                file,
                field,
                message,
            }
            | ModelError::Chain {
                file,
                field,
                message,
            } => invalid(file, field, message),
            ModelError::Capacity {
                file,
                field,
                found,
                capacity,
            } => invalid(
                file,
                field,
                format!("{found} exceed the compiled capacity of {capacity}"),
            ),
        }
    }
}

/// The immutable robot model with `N` degrees of freedom.
#[derive(Debug, Clone)]
pub struct Model<const N: usize> {
    frames: heapless::Vec<FrameSpec, MAX_FRAMES>,
    spheres: heapless::Vec<SphereSpec, MAX_SPHERES>,
    self_pairs: heapless::Vec<(u16, u16), MAX_SELF_PAIRS>,
    joint_names: [String; N],
    joint_frame: [usize; N],
    lower: SVector<f64, N>,
    upper: SVector<f64, N>,
    velocity: SVector<f64, N>,
    acceleration: SVector<f64, N>,
    ee_frame: usize,
}

impl<const N: usize> Model<N> {
    /// Loads `robot.toml` and the URDF it names (relative to the config file).
    pub fn load(config_path: &Path) -> Result<Self, ModelError> {
        let cfg = RobotConfig::load(config_path)?;
        let urdf_path = config_path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&cfg.model.urdf);
        let urdf_text = read_text(&urdf_path)?;
        Self::from_urdf_str(
            &urdf_text,
            &urdf_path.display().to_string(),
            &cfg,
            &config_path.display().to_string(),
        )
    }

    /// Builds a model from URDF text and a parsed config. `urdf_file` and `config_file`
    /// name the sources in errors.
    pub fn from_urdf_str(
        urdf: &str,
        urdf_file: &str,
        cfg: &RobotConfig,
        config_file: &str,
    ) -> Result<Self, ModelError> {
        let robot = urdf_rs::read_from_string(urdf).map_err(|e| ModelError::Urdf {
            file: urdf_file.to_owned(),
            message: e.to_string(),
        })?;
        Builder {
            robot: &robot,
            urdf_file,
            cfg,
            file: config_file,
        }
        .build()
    }

    /// The frames in parent-before-child order.
    pub fn frames(&self) -> &[FrameSpec] {
        &self.frames
    }
    /// Index of the frame with this link name.
    pub fn frame_index(&self, name: &str) -> Option<usize> {
        self.frames.iter().position(|f| f.name == name)
    }
    /// The collision spheres.
    pub fn spheres(&self) -> &[SphereSpec] {
        &self.spheres
    }
    /// Self-collision sphere pairs, as indices into [`Self::spheres`].
    pub fn self_pairs(&self) -> &[(u16, u16)] {
        &self.self_pairs
    }
    /// Joint names in DoF order.
    pub fn joint_names(&self) -> &[String; N] {
        &self.joint_names
    }
    /// The frame each DoF's joint moves (its child link).
    pub fn joint_frame(&self, dof: usize) -> usize {
        self.joint_frame[dof]
    }
    /// Lower position limits (m or rad); −∞ for continuous joints.
    pub fn lower(&self) -> &SVector<f64, N> {
        &self.lower
    }
    /// Upper position limits (m or rad); +∞ for continuous joints.
    pub fn upper(&self) -> &SVector<f64, N> {
        &self.upper
    }
    /// Velocity limits (m/s or rad/s), from the URDF.
    pub fn velocity_limit(&self) -> &SVector<f64, N> {
        &self.velocity
    }
    /// Acceleration limits (m/s² or rad/s²), from the config.
    pub fn acceleration_limit(&self) -> &SVector<f64, N> {
        &self.acceleration
    }
    /// The end-effector frame index.
    pub fn ee_frame(&self) -> usize {
        self.ee_frame
    }
    /// Whether collision sphere `i` is on the hand: its frame is moved by exactly the
    /// joints that move the end-effector frame (rigid with the tool).
    pub fn is_hand_sphere(&self, i: usize) -> bool {
        self.spheres
            .get(i)
            .is_some_and(|s| self.frames[s.frame].dof_mask == self.frames[self.ee_frame].dof_mask)
    }
    /// Whether DoF `dof` is revolute (or continuous), as opposed to prismatic.
    pub fn is_revolute(&self, dof: usize) -> bool {
        matches!(
            self.frames[self.joint_frame[dof]].motion,
            JointMotion::Revolute { .. }
        )
    }

    /// A copy of this model whose velocity limits are the element-wise minimum of its own
    /// and `v` (only ever stricter; NaN entries are ignored).
    pub fn with_stricter_velocity(&self, v: &SVector<f64, N>) -> Self {
        let mut m = self.clone();
        for i in 0..N {
            if v[i] < m.velocity[i] {
                m.velocity[i] = v[i];
            }
        }
        m
    }

    /// A copy of this model with another sphere set and self-collision pairs (indices into
    /// `spheres`). Used to reproduce the reference's link-origin spheres.
    pub fn with_spheres(
        &self,
        spheres: &[SphereSpec],
        pairs: &[(u16, u16)],
    ) -> Result<Self, ModelError> {
        let mut m = self.clone();
        m.spheres.clear();
        m.self_pairs.clear();
        for s in spheres {
            if s.frame >= m.frames.len()
                || s.radius.is_nan()
                || s.radius < 0.0
                || !finite3(&s.center)
            {
                return Err(invalid(
                    "<with_spheres>",
                    "sphere",
                    "bad frame, centre or radius",
                ));
            }
            m.spheres.push(*s).map_err(|_| ModelError::Capacity {
                file: "<with_spheres>".into(),
                field: "sphere".into(),
                found: spheres.len(),
                capacity: MAX_SPHERES,
            })?;
        }
        for &(a, b) in pairs {
            if a as usize >= spheres.len() || b as usize >= spheres.len() {
                return Err(invalid(
                    "<with_spheres>",
                    "pairs",
                    "sphere index out of range",
                ));
            }
            m.self_pairs
                .push((a, b))
                .map_err(|_| ModelError::Capacity {
                    file: "<with_spheres>".into(),
                    field: "pairs".into(),
                    found: pairs.len(),
                    capacity: MAX_SELF_PAIRS,
                })?;
        }
        Ok(m)
    }
}

fn finite3(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn invalid(file: &str, field: &str, message: &str) -> ModelError {
    ModelError::Invalid {
        file: file.to_owned(),
        field: field.to_owned(),
        message: message.to_owned(),
    }
}
