//! The immutable robot [`Model`]: built once from a URDF and a [`RobotConfig`], then shared
//! read-only by the kinematics, the fabrics controller and the grasp planner.
//!
//! Frames: every frame is a URDF link frame expressed relative to its parent link through
//! the joint's constant origin transform and the joint motion. Only links on a chain from
//! the root to a used link (the end effector, sphere links, self-collision links, extra
//! frames) are kept, in parent-before-child order, so one forward pass computes them all.

use crate::config::{read_text, ConfigError, RobotConfig};
use nalgebra::{Matrix3, Rotation3, SVector, Unit, Vector3};
use std::collections::HashMap;
use std::path::Path;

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

struct Builder<'a> {
    robot: &'a urdf_rs::Robot,
    urdf_file: &'a str,
    cfg: &'a RobotConfig,
    file: &'a str,
}

impl Builder<'_> {
    fn build<const N: usize>(&self) -> Result<Model<N>, ModelError> {
        let cfg = self.cfg;
        let file = self.file;
        if cfg.model.joints.len() != N {
            return Err(ModelError::DofCount {
                file: file.into(),
                expected: N,
                found: cfg.model.joints.len(),
            });
        }
        if N > 64 {
            return Err(invalid(
                file,
                "model.joints",
                "at most 64 DoF are supported",
            ));
        }
        if cfg.limits.acceleration.len() != N {
            return Err(invalid(
                file,
                "limits.acceleration",
                &format!(
                    "has {} values, model.joints has {N}",
                    cfg.limits.acceleration.len()
                ),
            ));
        }

        // Names must be unique in the URDF: a second joint or link of the same name would
        // silently replace the first in every lookup below.
        let mut seen = std::collections::HashSet::new();
        for j in &self.robot.joints {
            if !seen.insert(j.name.as_str()) {
                return Err(invalid(
                    self.urdf_file,
                    &format!("joint \"{}\"", j.name),
                    "defined twice",
                ));
            }
        }
        let mut seen = std::collections::HashSet::new();
        for l in &self.robot.links {
            if !seen.insert(l.name.as_str()) {
                return Err(invalid(
                    self.urdf_file,
                    &format!("link \"{}\"", l.name),
                    "defined twice",
                ));
            }
        }
        let mut children = std::collections::HashSet::new();
        for j in &self.robot.joints {
            if !children.insert(j.child.link.as_str()) {
                return Err(invalid(
                    self.urdf_file,
                    &format!("joint \"{}\" <child>", j.name),
                    &format!("link \"{}\" is the child of two joints", j.child.link),
                ));
            }
        }

        // Child link name -> joint, and link existence.
        let joint_by_child: HashMap<&str, &urdf_rs::Joint> = self
            .robot
            .joints
            .iter()
            .map(|j| (j.child.link.as_str(), j))
            .collect();
        let links: std::collections::HashSet<&str> =
            self.robot.links.iter().map(|l| l.name.as_str()).collect();
        let need_link = |name: &str, field: String| -> Result<(), ModelError> {
            if links.contains(name) {
                Ok(())
            } else {
                Err(ModelError::MissingLink {
                    file: file.into(),
                    field,
                    name: name.into(),
                })
            }
        };
        need_link(&cfg.model.root, "model.root".into())?;
        need_link(&cfg.model.end_effector, "model.end_effector".into())?;
        for (i, s) in cfg.spheres.iter().enumerate() {
            need_link(&s.link, format!("sphere[{i}].link"))?;
        }
        for (i, [a, b]) in cfg.self_collision.pairs.iter().enumerate() {
            need_link(a, format!("self_collision.pairs[{i}][0]"))?;
            need_link(b, format!("self_collision.pairs[{i}][1]"))?;
        }
        for (i, f) in cfg.model.extra_frames.iter().enumerate() {
            need_link(f, format!("model.extra_frames[{i}]"))?;
        }
        let mut dof_of_joint: HashMap<&str, usize> = HashMap::new();
        for (i, name) in cfg.model.joints.iter().enumerate() {
            if !self.robot.joints.iter().any(|j| &j.name == name) {
                return Err(ModelError::MissingJoint {
                    file: file.into(),
                    field: format!("model.joints[{i}]"),
                    name: name.clone(),
                });
            }
            if dof_of_joint.insert(name.as_str(), i).is_some() {
                return Err(invalid(
                    file,
                    &format!("model.joints[{i}]"),
                    &format!("joint \"{name}\" is listed twice"),
                ));
            }
        }

        // Used links, each with the field that asked for it (for chain errors).
        let mut used: Vec<(String, String)> = vec![(
            cfg.model.end_effector.clone(),
            "model.end_effector".to_owned(),
        )];
        used.extend(
            cfg.spheres
                .iter()
                .enumerate()
                .map(|(i, s)| (s.link.clone(), format!("sphere[{i}].link"))),
        );
        for (i, [a, b]) in cfg.self_collision.pairs.iter().enumerate() {
            used.push((a.clone(), format!("self_collision.pairs[{i}][0]")));
            used.push((b.clone(), format!("self_collision.pairs[{i}][1]")));
        }
        used.extend(
            cfg.model
                .extra_frames
                .iter()
                .enumerate()
                .map(|(i, f)| (f.clone(), format!("model.extra_frames[{i}]"))),
        );

        let mut frames: heapless::Vec<FrameSpec, MAX_FRAMES> = heapless::Vec::new();
        let mut index: HashMap<String, usize> = HashMap::new();
        let mut joint_frame = [usize::MAX; N];
        let root_frame = FrameSpec {
            name: cfg.model.root.clone(),
            parent: None,
            joint_name: String::new(),
            origin_rotation: Matrix3::identity(),
            origin_translation: Vector3::zeros(),
            motion: JointMotion::Fixed,
            dof_mask: 0,
        };
        self.push_frame(&mut frames, root_frame)?;
        index.insert(cfg.model.root.clone(), 0);

        for (link, field) in &used {
            // Walk up to the root (or a known frame), collecting joints.
            let mut chain: Vec<&urdf_rs::Joint> = Vec::new();
            let mut cur = link.as_str();
            while !index.contains_key(cur) {
                match joint_by_child.get(cur) {
                    Some(j) => {
                        chain.push(j);
                        cur = j.parent.link.as_str();
                    }
                    None => {
                        return Err(ModelError::Chain {
                            file: file.into(),
                            field: field.clone(),
                            message: format!(
                                "link \"{link}\" is not below the root \"{}\"",
                                cfg.model.root
                            ),
                        })
                    }
                }
            }
            for j in chain.into_iter().rev() {
                let parent = index[j.parent.link.as_str()];
                let motion = self.motion(j, &dof_of_joint, link, field)?;
                let mut dof_mask = frames[parent].dof_mask;
                match motion {
                    JointMotion::Revolute { dof, .. } | JointMotion::Prismatic { dof, .. } => {
                        dof_mask |= 1 << dof;
                        joint_frame[dof] = frames.len();
                    }
                    JointMotion::Fixed => {}
                }
                let o = &j.origin;
                let origin_translation = Vector3::new(o.xyz[0], o.xyz[1], o.xyz[2]);
                let rot = Rotation3::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]);
                if !finite3(&origin_translation) || !o.rpy.iter().all(|v| v.is_finite()) {
                    return Err(invalid(
                        self.urdf_file,
                        &format!("joint \"{}\" origin", j.name),
                        "non-finite number",
                    ));
                }
                index.insert(j.child.link.clone(), frames.len());
                self.push_frame(
                    &mut frames,
                    FrameSpec {
                        name: j.child.link.clone(),
                        parent: Some(parent),
                        joint_name: j.name.clone(),
                        origin_rotation: *rot.matrix(),
                        origin_translation,
                        motion,
                        dof_mask,
                    },
                )?;
            }
        }
        for (dof, f) in joint_frame.iter().enumerate() {
            if *f == usize::MAX {
                return Err(ModelError::Chain {
                    file: file.into(),
                    field: format!("model.joints[{dof}]"),
                    message: format!(
                        "joint \"{}\" is on no chain from the root to the end effector or a collision link",
                        cfg.model.joints[dof]
                    ),
                });
            }
        }

        // Limits.
        let mut lower = SVector::<f64, N>::zeros();
        let mut upper = SVector::<f64, N>::zeros();
        let mut velocity = SVector::<f64, N>::zeros();
        let mut acceleration = SVector::<f64, N>::zeros();
        for dof in 0..N {
            let name = &cfg.model.joints[dof];
            let j = self
                .robot
                .joints
                .iter()
                .find(|j| &j.name == name)
                .expect("checked above");
            let lim = &j.limit;
            let field = format!("joint \"{name}\" <limit>");
            let continuous = matches!(j.joint_type, urdf_rs::JointType::Continuous);
            if continuous {
                lower[dof] = f64::NEG_INFINITY;
                upper[dof] = f64::INFINITY;
            } else {
                if !lim.lower.is_finite() || !lim.upper.is_finite() {
                    return Err(invalid(self.urdf_file, &field, "non-finite position limit"));
                }
                if lim.lower >= lim.upper {
                    return Err(invalid(
                        self.urdf_file,
                        &field,
                        &format!("lower {} >= upper {}", lim.lower, lim.upper),
                    ));
                }
                lower[dof] = lim.lower;
                upper[dof] = lim.upper;
            }
            if !(lim.velocity.is_finite() && lim.velocity > 0.0 && lim.velocity <= 20.0) {
                return Err(invalid(
                    self.urdf_file,
                    &field,
                    &format!(
                        "velocity limit {} must be in (0, 20] (m/s or rad/s)",
                        lim.velocity
                    ),
                ));
            }
            velocity[dof] = lim.velocity;
            let a = cfg.limits.acceleration[dof];
            if !(a.is_finite() && a > 0.0 && a <= 100.0) {
                return Err(invalid(
                    file,
                    &format!("limits.acceleration[{dof}]"),
                    &format!("{a} must be in (0, 100] (m/s² or rad/s²)"),
                ));
            }
            acceleration[dof] = a;
        }

        // Spheres.
        if cfg.spheres.len() > MAX_SPHERES {
            return Err(ModelError::Capacity {
                file: file.into(),
                field: "sphere".into(),
                found: cfg.spheres.len(),
                capacity: MAX_SPHERES,
            });
        }
        let mut spheres = heapless::Vec::new();
        for (i, s) in cfg.spheres.iter().enumerate() {
            let center = Vector3::from(s.center);
            if !finite3(&center) || center.norm() > 5.0 {
                return Err(invalid(
                    file,
                    &format!("sphere[{i}].center"),
                    "must be finite and within 5 m of its link's origin",
                ));
            }
            if !(s.radius.is_finite() && s.radius > 0.0 && s.radius <= 2.0) {
                return Err(invalid(
                    file,
                    &format!("sphere[{i}].radius"),
                    &format!("{} must be in (0, 2] m", s.radius),
                ));
            }
            // Capacity checked above.
            let _ = spheres.push(SphereSpec {
                frame: index[s.link.as_str()],
                center,
                radius: s.radius,
            });
        }

        // Self-collision pairs, expanded to sphere pairs.
        let mut self_pairs = heapless::Vec::new();
        let mut expanded = 0usize;
        for (i, [a, b]) in cfg.self_collision.pairs.iter().enumerate() {
            let (fa, fb) = (index[a.as_str()], index[b.as_str()]);
            if fa == fb {
                return Err(invalid(
                    file,
                    &format!("self_collision.pairs[{i}]"),
                    "a link cannot collide with itself",
                ));
            }
            let sa: Vec<usize> = (0..spheres.len())
                .filter(|&k| spheres[k].frame == fa)
                .collect();
            let sb: Vec<usize> = (0..spheres.len())
                .filter(|&k| spheres[k].frame == fb)
                .collect();
            if sa.is_empty() || sb.is_empty() {
                let missing = if sa.is_empty() { a } else { b };
                return Err(invalid(
                    file,
                    &format!("self_collision.pairs[{i}]"),
                    &format!("link \"{missing}\" has no collision spheres"),
                ));
            }
            for &x in &sa {
                for &y in &sb {
                    expanded += 1;
                    let _ = self_pairs.push((x as u16, y as u16));
                }
            }
        }
        if expanded > MAX_SELF_PAIRS {
            return Err(ModelError::Capacity {
                file: file.into(),
                field: "self_collision.pairs (expanded to sphere pairs)".into(),
                found: expanded,
                capacity: MAX_SELF_PAIRS,
            });
        }

        let joint_names = std::array::from_fn(|i| cfg.model.joints[i].clone());
        Ok(Model {
            ee_frame: index[cfg.model.end_effector.as_str()],
            frames,
            spheres,
            self_pairs,
            joint_names,
            joint_frame,
            lower,
            upper,
            velocity,
            acceleration,
        })
    }

    fn push_frame(
        &self,
        frames: &mut heapless::Vec<FrameSpec, MAX_FRAMES>,
        f: FrameSpec,
    ) -> Result<(), ModelError> {
        frames.push(f).map_err(|_| ModelError::Capacity {
            file: self.urdf_file.into(),
            field: "links on the used chains".into(),
            found: MAX_FRAMES + 1,
            capacity: MAX_FRAMES,
        })
    }

    fn motion(
        &self,
        j: &urdf_rs::Joint,
        dof_of_joint: &HashMap<&str, usize>,
        link: &str,
        field: &str,
    ) -> Result<JointMotion, ModelError> {
        use urdf_rs::JointType as T;
        let dof = dof_of_joint.get(j.name.as_str()).copied();
        let axis = || -> Result<Unit<Vector3<f64>>, ModelError> {
            let a = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
            if !finite3(&a) || a.norm() < 1e-9 {
                return Err(invalid(
                    self.urdf_file,
                    &format!("joint \"{}\" <axis>", j.name),
                    "axis must be finite and non-zero",
                ));
            }
            Ok(Unit::new_normalize(a))
        };
        let movable = |dof: Option<usize>| -> Result<usize, ModelError> {
            dof.ok_or_else(|| ModelError::Chain {
                file: self.file.into(),
                field: field.into(),
                message: format!(
                    "the chain to link \"{link}\" passes movable joint \"{}\", which model.joints does not list",
                    j.name
                ),
            })
        };
        Ok(match j.joint_type {
            T::Fixed => {
                if dof.is_some() {
                    return Err(invalid(
                        self.file,
                        "model.joints",
                        &format!("joint \"{}\" is fixed and cannot be a DoF", j.name),
                    ));
                }
                JointMotion::Fixed
            }
            T::Revolute | T::Continuous => JointMotion::Revolute {
                dof: movable(dof)?,
                axis: axis()?,
                limited: matches!(j.joint_type, T::Revolute),
            },
            T::Prismatic => JointMotion::Prismatic {
                dof: movable(dof)?,
                axis: axis()?,
            },
            _ => {
                return Err(invalid(
                    self.urdf_file,
                    &format!("joint \"{}\"", j.name),
                    "floating, planar and spherical joints are not supported; split them into prismatic/revolute joints",
                ))
            }
        })
    }
}
