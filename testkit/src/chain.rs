//! [`ChainModel`]: an independent implementation of the planner's [`Kinematics`], a small
//! serial-tree model built directly from URDF text (revolute, continuous, prismatic, fixed
//! joints). The planner itself runs on `rgf_planner::controller_kin::ControllerKin` (the
//! controller's model); this one shares no code with it, so the tests and the planner
//! benchmark use it as the oracle that recomputes kinematics, Jacobians and constraint
//! violations.

use nalgebra::{Matrix3, Vector3};
use rgf_planner::kin::{Config, Jac3, Kinematics, JOINTS, NQ};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    Fixed,
    Revolute(usize),
    Prismatic(usize),
}

#[derive(Debug, Clone)]
struct Link {
    name: String,
    parent: Option<usize>,
    origin_p: Vector3<f64>,
    origin_r: Matrix3<f64>,
    axis: Vector3<f64>,
    motion: Motion,
}

/// Serial-tree kinematics straight from URDF text (revolute, continuous, prismatic, fixed).
#[derive(Debug, Clone)]
pub struct ChainModel {
    links: Vec<Link>,
    lower: Config,
    upper: Config,
    /// For every link: the moving ancestors (link indices whose joint moves), root first.
    chains: Vec<Vec<usize>>,
    pos: Vec<Vector3<f64>>,
    rot: Vec<Matrix3<f64>>,
}

/// Errors building a [`ChainModel`] from URDF text.
#[derive(Debug, thiserror::Error)]
pub enum ChainError {
    /// The URDF did not parse.
    #[error("URDF: {0}")]
    Urdf(String),
    /// A joint the planner needs is missing or has the wrong type.
    #[error("URDF: joint `{0}` {1}")]
    Joint(String, &'static str),
}

fn rpy(r: f64, p: f64, y: f64) -> Matrix3<f64> {
    let (sr, cr) = r.sin_cos();
    let (sp, cp) = p.sin_cos();
    let (sy, cy) = y.sin_cos();
    Matrix3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

fn axis_angle(k: &Vector3<f64>, a: f64) -> Matrix3<f64> {
    let kx = Matrix3::new(0.0, -k.z, k.y, k.z, 0.0, -k.x, -k.y, k.x, 0.0);
    Matrix3::identity() + kx * a.sin() + kx * kx * (1.0 - a.cos())
}

impl ChainModel {
    /// Builds the model from URDF text; the root is the link that is nobody's child.
    pub fn from_urdf_str(text: &str) -> Result<Self, ChainError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| ChainError::Urdf(e.to_string()))?;
        let mut names: Vec<String> = robot.links.iter().map(|l| l.name.clone()).collect();
        let idx = |names: &Vec<String>, n: &str| names.iter().position(|x| x == n);
        let mut links: Vec<Link> = names
            .iter()
            .map(|n| Link {
                name: n.clone(),
                parent: None,
                origin_p: Vector3::zeros(),
                origin_r: Matrix3::identity(),
                axis: Vector3::x(),
                motion: Motion::Fixed,
            })
            .collect();
        let mut lower = [0.0; NQ];
        let mut upper = [0.0; NQ];
        let mut found = [false; NQ];
        for j in &robot.joints {
            let c = match idx(&names, &j.child.link) {
                Some(c) => c,
                None => {
                    names.push(j.child.link.clone());
                    links.push(Link {
                        name: j.child.link.clone(),
                        parent: None,
                        origin_p: Vector3::zeros(),
                        origin_r: Matrix3::identity(),
                        axis: Vector3::x(),
                        motion: Motion::Fixed,
                    });
                    links.len() - 1
                }
            };
            let p = idx(&names, &j.parent.link).ok_or_else(|| {
                ChainError::Urdf(format!("joint `{}`: unknown parent link", j.name))
            })?;
            let qi = JOINTS.iter().position(|n| *n == j.name);
            let ax = Vector3::from(j.axis.xyz.0);
            let motion = match (&j.joint_type, qi) {
                (urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous, Some(i)) => {
                    Motion::Revolute(i)
                }
                (urdf_rs::JointType::Prismatic, Some(i)) => Motion::Prismatic(i),
                (urdf_rs::JointType::Fixed, None) => Motion::Fixed,
                (_, Some(_)) => {
                    return Err(ChainError::Joint(
                        j.name.clone(),
                        "must be revolute or prismatic",
                    ))
                }
                (_, None) => {
                    return Err(ChainError::Joint(
                        j.name.clone(),
                        "is movable but not a planner joint",
                    ))
                }
            };
            if let Some(i) = qi {
                lower[i] = j.limit.lower;
                upper[i] = j.limit.upper;
                found[i] = true;
            }
            let o = &j.origin;
            links[c].parent = Some(p);
            links[c].origin_p = Vector3::from(o.xyz.0);
            links[c].origin_r = rpy(o.rpy.0[0], o.rpy.0[1], o.rpy.0[2]);
            links[c].axis = ax.normalize();
            links[c].motion = motion;
        }
        if let Some(i) = found.iter().position(|f| !f) {
            return Err(ChainError::Joint(JOINTS[i].to_string(), "is missing"));
        }
        // topological order: parents before children
        let n = links.len();
        let mut order: Vec<usize> = Vec::with_capacity(n);
        let mut placed = vec![false; n];
        while order.len() < n {
            let before = order.len();
            for i in 0..n {
                if !placed[i] && links[i].parent.is_none_or(|p| placed[p]) {
                    placed[i] = true;
                    order.push(i);
                }
            }
            if order.len() == before {
                return Err(ChainError::Urdf("kinematic loop".into()));
            }
        }
        let mut remap = vec![0; n];
        for (new, &old) in order.iter().enumerate() {
            remap[old] = new;
        }
        let mut sorted: Vec<Link> = order.iter().map(|&o| links[o].clone()).collect();
        for l in &mut sorted {
            l.parent = l.parent.map(|p| remap[p]);
        }
        let chains = (0..n)
            .map(|i| {
                let mut c = Vec::new();
                let mut k = Some(i);
                while let Some(j) = k {
                    if sorted[j].motion != Motion::Fixed {
                        c.push(j);
                    }
                    k = sorted[j].parent;
                }
                c.reverse();
                c
            })
            .collect();
        Ok(Self {
            pos: vec![Vector3::zeros(); n],
            rot: vec![Matrix3::identity(); n],
            links: sorted,
            lower,
            upper,
            chains,
        })
    }

    /// Joint world axis and a point on it, for the moving link `l` (after `update`).
    fn joint_axis(&self, l: usize) -> Vector3<f64> {
        self.rot[l] * self.links[l].axis
    }
}

impl Kinematics for ChainModel {
    fn frame_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }
    fn lower(&self) -> Config {
        self.lower
    }
    fn upper(&self) -> Config {
        self.upper
    }
    fn update(&mut self, q: &Config) {
        for i in 0..self.links.len() {
            let l = &self.links[i];
            let (pp, pr) = match l.parent {
                Some(p) => (self.pos[p], self.rot[p]),
                None => (Vector3::zeros(), Matrix3::identity()),
            };
            let mut p = pp + pr * l.origin_p;
            let mut r = pr * l.origin_r;
            match l.motion {
                Motion::Fixed => {}
                Motion::Revolute(k) => r *= axis_angle(&l.axis, q[k]),
                Motion::Prismatic(k) => p += r * (l.axis * q[k]),
            }
            self.pos[i] = p;
            self.rot[i] = r;
        }
    }
    fn point(&mut self, frame: usize, p: &mut Vector3<f64>, j: &mut Jac3) {
        *p = self.pos[frame];
        j.fill(0.0);
        for &l in &self.chains[frame] {
            let w = self.joint_axis(l);
            match self.links[l].motion {
                Motion::Revolute(k) => j.set_column(k, &w.cross(&(*p - self.pos[l]))),
                Motion::Prismatic(k) => j.set_column(k, &w),
                Motion::Fixed => {}
            }
        }
    }
    fn axis(&mut self, frame: usize, e_local: &Vector3<f64>, e: &mut Vector3<f64>, j: &mut Jac3) {
        *e = self.rot[frame] * e_local;
        j.fill(0.0);
        for &l in &self.chains[frame] {
            if let Motion::Revolute(k) = self.links[l].motion {
                let w = self.joint_axis(l);
                j.set_column(k, &w.cross(e));
            }
        }
    }
    fn rotation(&self, frame: usize) -> Matrix3<f64> {
        self.rot[frame]
    }
    fn joint_axes(&mut self, frame: usize, w: &mut Jac3) {
        w.fill(0.0);
        for &l in &self.chains[frame] {
            if let Motion::Revolute(k) = self.links[l].motion {
                w.set_column(k, &self.joint_axis(l));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rgf_planner::kin::DINOVA_URDF;

    fn model() -> ChainModel {
        ChainModel::from_urdf_str(DINOVA_URDF).unwrap()
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let mut m = model();
        let q: Config = [0.3, -0.2, 0.7, 0.2, -0.4, 1.1, 0.5, -0.6, 0.9];
        for name in ["chassis_link", "upper_wrist_link", "tool_frame"] {
            let f = m.frame_index(name).unwrap();
            m.update(&q);
            let (mut p, mut j) = (Vector3::zeros(), Jac3::zeros());
            m.point(f, &mut p, &mut j);
            let (mut e, mut je) = (Vector3::zeros(), Jac3::zeros());
            m.axis(f, &Vector3::z(), &mut e, &mut je);
            for k in 0..NQ {
                let h = 1e-6;
                let mut qp = q;
                qp[k] += h;
                let mut qm = q;
                qm[k] -= h;
                let (mut pp, mut pm, mut ep, mut em) = (
                    Vector3::zeros(),
                    Vector3::zeros(),
                    Vector3::zeros(),
                    Vector3::zeros(),
                );
                let mut tmp = Jac3::zeros();
                m.update(&qp);
                m.point(f, &mut pp, &mut tmp);
                m.axis(f, &Vector3::z(), &mut ep, &mut tmp);
                m.update(&qm);
                m.point(f, &mut pm, &mut tmp);
                m.axis(f, &Vector3::z(), &mut em, &mut tmp);
                let dp = (pp - pm) / (2.0 * h);
                let de = (ep - em) / (2.0 * h);
                assert!((dp - j.column(k)).norm() < 1e-7, "{name} dp/dq{k}");
                assert!((de - je.column(k)).norm() < 1e-7, "{name} de/dq{k}");
            }
        }
    }

    #[test]
    fn limits_from_urdf() {
        let m = model();
        assert_eq!(m.lower()[0], -10.0);
        assert!((m.upper()[3] - 2.6896).abs() < 1e-12);
    }
}
