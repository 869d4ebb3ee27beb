//! Building a [`Model`] from a parsed URDF and a [`RobotConfig`]: the used chains, the DoF
//! order, the limits and the spheres, every inconsistency an error naming its file and field.

use super::{finite3, invalid, FrameSpec, JointMotion, Model, ModelError, SphereSpec};
use super::{MAX_FRAMES, MAX_SELF_PAIRS, MAX_SPHERES};
use crate::config::RobotConfig;
use nalgebra::{Matrix3, Rotation3, SVector, Unit, Vector3};
use std::collections::HashMap;

pub(super) struct Builder<'a> {
    pub(super) robot: &'a urdf_rs::Robot,
    pub(super) urdf_file: &'a str,
    pub(super) cfg: &'a RobotConfig,
    pub(super) file: &'a str,
}

impl Builder<'_> {
    pub(super) fn build<const N: usize>(&self) -> Result<Model<N>, ModelError> {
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

        // Limits and spheres: value errors are collected (every bad value is reported),
        // structural ones above end the build at once.
        let mut bad: Vec<ModelError> = Vec::new();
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
                    bad.push(invalid(self.urdf_file, &field, "non-finite position limit"));
                } else if lim.lower >= lim.upper {
                    bad.push(invalid(
                        self.urdf_file,
                        &field,
                        &format!("lower {} >= upper {}", lim.lower, lim.upper),
                    ));
                }
                lower[dof] = lim.lower;
                upper[dof] = lim.upper;
            }
            if !(lim.velocity.is_finite() && lim.velocity > 0.0 && lim.velocity <= 20.0) {
                bad.push(invalid(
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
                bad.push(invalid(
                    file,
                    &format!("limits.acceleration[{dof}]"),
                    &format!("{a} must be in (0, 100] (m/s² or rad/s²)"),
                ));
            }
            acceleration[dof] = a;
        }

        // Spheres.
        if cfg.spheres.len() > MAX_SPHERES {
            bad.push(ModelError::Capacity {
                file: file.into(),
                field: "sphere".into(),
                found: cfg.spheres.len(),
                capacity: MAX_SPHERES,
            });
            return Err(ModelError::all(bad));
        }
        let mut spheres = heapless::Vec::new();
        for (i, s) in cfg.spheres.iter().enumerate() {
            let center = Vector3::from(s.center);
            if !finite3(&center) || center.norm() > 5.0 {
                bad.push(invalid(
                    file,
                    &format!("sphere[{i}].center"),
                    "must be finite and within 5 m of its link's origin",
                ));
            }
            if !(s.radius.is_finite() && s.radius > 0.0 && s.radius <= 2.0) {
                bad.push(invalid(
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

        if !bad.is_empty() {
            return Err(ModelError::all(bad));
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
