//! The kinematic quantities the grasp NLP needs, behind a small trait.
//!
//! [`Kinematics`] is what the NLP asks of a robot model: after [`Kinematics::update`] at a
//! configuration, the world position of a frame origin with its 3×9 Jacobian and the world
//! direction of a frame-fixed axis with its 3×9 Jacobian. Two implementations exist:
//! [`ChainModel`], a small serial-chain model built directly from URDF text in this crate
//! (also used by the tests as an independent recomputation), and the adapter over the
//! controller crate's `Model`/`Data` (see [`crate::controller_kin`]).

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

/// Errors loading a robot model.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The URDF did not parse.
    #[error("URDF: {0}")]
    Urdf(String),
    /// A joint the planner needs is missing or has the wrong type.
    #[error("URDF: joint `{0}` {1}")]
    Joint(String, &'static str),
    /// Controller model failed to load.
    #[error("robot model: {0}")]
    Controller(String),
}

pub(crate) fn rpy(r: f64, p: f64, y: f64) -> Matrix3<f64> {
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
    pub fn from_urdf_str(text: &str) -> Result<Self, ModelError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| ModelError::Urdf(e.to_string()))?;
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
                ModelError::Urdf(format!("joint `{}`: unknown parent link", j.name))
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
                    return Err(ModelError::Joint(
                        j.name.clone(),
                        "must be revolute or prismatic",
                    ))
                }
                (_, None) => {
                    return Err(ModelError::Joint(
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
            return Err(ModelError::Joint(JOINTS[i].to_string(), "is missing"));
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
                return Err(ModelError::Urdf("kinematic loop".into()));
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

/// The project's robot model text (deploy/dinova), embedded as the default.
pub const DINOVA_URDF: &str = include_str!("../../deploy/dinova/dingo_kinova.urdf");

#[cfg(test)]
mod tests {
    use super::*;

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
