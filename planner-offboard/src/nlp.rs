//! The grasp NLP of `rgf-grasp-problem/1`: cost, constraints and their first derivatives.
//!
//! Decision variables x = [q_1; …; q_{N−1}] (q_0 = `q_start` is fixed), nx = 9(N−1).
//! - cost f = ½ Σ_{t=0}^{N−1} ‖q_{t−1} − 2q_t + q_{t+1}‖², q_{−1} = q_0, q_N = q_{N−1}:
//!   an exact quadratic, Hessian `kron(M, I₉)` with M the (N−1)×(N−1) tail of DᵀD;
//! - joint limits: simple bounds on x (kept exactly by the SQP);
//! - collision, t = 1..N−1: g = ‖p_link(q_t) − c‖ − (r_link + r_obs + clearance) ≥ 0;
//! - grasp position at q_{N−1}: |p_ee − p_g| ≤ tol per coordinate;
//! - alignment, written as the equivalent ball ‖x_ee − a_g‖ ≤ ρ = √(2(1 − cos tol)) (a cone
//!   constraint in the QP; the dot-product form has a vanishing gradient at its optimum);
//! - approach: cos θ_max ≤ z_ee·z_g ≤ cos θ_min.
//!
//! Why over 600 lines: one formulation, each derivative beside its constraint (about 620 lines of
//! code). Its tests against finite differences, on rgf-testkit's independent `ChainModel`,
//! are rgf-testkit's `tests/nlp_derivatives.rs`.

use crate::kin::{Config, Jac3, Kinematics, NQ};
use crate::problem::{Obstacle, Problem};
use nalgebra::{Matrix3, Vector3};

/// A scalar constraint row: value and gradient with respect to one waypoint.
#[derive(Debug, Clone, Copy, Default)]
pub struct Row {
    /// Waypoint index t (1..N−1).
    pub t: usize,
    /// Constraint value.
    pub val: f64,
    /// Gradient with respect to q_t.
    pub grad: [f64; NQ],
}

/// Which constraint is (most) violated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Constraint {
    /// q_0 differs from q_start.
    Start,
    /// Joint `j` of waypoint `t` outside its limits.
    JointLimit {
        /// waypoint
        t: usize,
        /// joint
        j: usize,
    },
    /// Collision link `link` against obstacle `obstacle` at waypoint `t`.
    Collision {
        /// waypoint
        t: usize,
        /// collision link index
        link: usize,
        /// obstacle index
        obstacle: usize,
    },
    /// Grasp position coordinate.
    Position(usize),
    /// Axis alignment.
    Align,
    /// Approach-angle interval.
    Approach,
}

impl std::fmt::Display for Constraint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Constraint::Start => write!(f, "start"),
            Constraint::JointLimit { t, j } => write!(
                f,
                "joint_limits (waypoint {t}, joint {})",
                crate::kin::JOINTS[*j]
            ),
            Constraint::Collision { t, link, obstacle } => {
                write!(
                    f,
                    "collision (waypoint {t}, link {link}, obstacle {obstacle})"
                )
            }
            Constraint::Position(i) => write!(f, "position ({})", ["x", "y", "z"][*i]),
            Constraint::Align => write!(f, "align"),
            Constraint::Approach => write!(f, "approach"),
        }
    }
}

/// Values and first derivatives of the NLP at one point.
#[derive(Debug, Clone)]
pub struct Linearization {
    /// Cost.
    pub f: f64,
    /// Cost gradient (nx).
    pub grad: Vec<f64>,
    /// Collision rows, ordered t, link, obstacle.
    pub coll: Vec<Row>,
    /// p_ee − p_g, per coordinate (at t = N−1).
    pub pos: [Row; 3],
    /// z_ee · z_g.
    pub approach: Row,
    /// x_ee − a_g and its Jacobian.
    pub align_v: Vector3<f64>,
    /// Jacobian of x_ee.
    pub align_j: Jac3,
    /// End-effector position at q_{N−1}.
    pub ee_p: Vector3<f64>,
    /// End-effector rotation at q_{N−1}.
    pub ee_r: Matrix3<f64>,
    /// Per (waypoint t−1, link): position Jacobian of the link frame origin.
    pub link_j: Vec<Jac3>,
    /// Per (waypoint t−1, link): world joint axes (zero columns for prismatic/other joints).
    pub link_w: Vec<Jac3>,
    /// Per collision row: unit direction obstacle → link and the distance.
    pub coll_u: Vec<(Vector3<f64>, f64)>,
    /// End-effector position Jacobian at q_{N−1}.
    pub ee_j: Jac3,
    /// End-effector joint axes at q_{N−1}.
    pub ee_w: Jac3,
    /// Jacobian of the approach axis z_ee.
    pub approach_j: Jac3,
}

/// Multipliers of the QP's nonlinear rows (Clarabel's dual z, sign as in its Aᵀz).
#[derive(Debug, Clone, Copy)]
pub struct Multipliers<'a> {
    /// Collision rows.
    pub coll: &'a [f64],
    /// Position rows: (upper, lower) per coordinate.
    pub pos: [(f64, f64); 3],
    /// Approach rows (lower, upper).
    pub approach: (f64, f64),
    /// Alignment cone rows 1..3.
    pub align: [f64; 3],
}

/// One grasp NLP instance, bound to frame indices of a kinematic model.
#[derive(Debug, Clone)]
pub struct GraspNlp {
    /// Waypoints N.
    pub n_wp: usize,
    /// Number of decision variables 9(N−1).
    pub nx: usize,
    /// q_0.
    pub q0: Config,
    /// Lower joint limits.
    pub lower: Config,
    /// Upper joint limits.
    pub upper: Config,
    ee: usize,
    links: Vec<(usize, f64)>,
    /// Obstacles.
    pub obstacles: Vec<Obstacle>,
    ctol: f64,
    /// Grasp point.
    pub pg: Vector3<f64>,
    /// Candidate's align axis (world).
    pub a_g: Vector3<f64>,
    /// Candidate's approach axis (world).
    pub z_g: Vector3<f64>,
    e_align: Vector3<f64>,
    e_approach: Vector3<f64>,
    /// SOC radius of the alignment ball.
    pub rho: f64,
    cos_align: f64,
    /// cos θ_max (lower bound of z_ee·z_g).
    pub cos_lo: f64,
    /// cos θ_min (upper bound of z_ee·z_g).
    pub cos_hi: f64,
    /// Whether the upper approach bound can bind (θ_min > 0).
    pub has_upper: bool,
    /// Position tolerance.
    pub pos_tol: f64,
    /// Cost Hessian coefficients (N−1)×(N−1), row-major; the Hessian is kron(M, I₉).
    pub m: Vec<f64>,
    /// Coefficients of q_0 in the gradient: grad_t += m0[t]·q_0.
    m0: Vec<f64>,
}

/// Problem ↔ model mismatch.
#[derive(Debug, thiserror::Error)]
pub enum NlpError {
    /// A frame named in the problem is not in the model.
    #[error("field `{0}`: unknown frame `{1}`")]
    UnknownFrame(&'static str, String),
    /// The QP could not be set up.
    #[error("QP setup: {0}")]
    Qp(String),
    /// The solver settings cannot produce an answer (a zero time budget or iteration count).
    #[error("solver settings: {0}")]
    Settings(String),
}

fn unit(i: usize) -> Vector3<f64> {
    let mut e = Vector3::zeros();
    e[i] = 1.0;
    e
}

impl GraspNlp {
    /// Binds a problem to a model.
    pub fn new(p: &Problem, kin: &impl Kinematics) -> Result<Self, NlpError> {
        let n_wp = p.waypoints;
        let ee = kin
            .frame_index(&p.ee_frame)
            .ok_or_else(|| NlpError::UnknownFrame("ee_frame", p.ee_frame.clone()))?;
        let mut links = Vec::with_capacity(p.collision_links.len());
        for c in &p.collision_links {
            let f = kin
                .frame_index(&c.link)
                .ok_or_else(|| NlpError::UnknownFrame("collision_links.link", c.link.clone()))?;
            links.push((f, c.radius));
        }
        let o = p.grasp.orientation;
        let rg = rgf_controller::quat::to_rotation(o);
        let ia = p.grasp.align_axis.index();
        let iz = p.grasp.approach_axis.index();
        // D (N×N): rows q_{t−1} − 2 q_t + q_{t+1} with the virtual end points; M = DᵀD.
        let n = n_wp;
        let mut d = vec![0.0; n * n];
        for t in 0..n {
            d[t * n + t.saturating_sub(1)] += 1.0;
            d[t * n + t] -= 2.0;
            d[t * n + (t + 1).min(n - 1)] += 1.0;
        }
        let mut full = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                full[i * n + j] = (0..n).map(|k| d[k * n + i] * d[k * n + j]).sum();
            }
        }
        let m = (1..n)
            .flat_map(|i| (1..n).map(move |j| (i, j)))
            .map(|(i, j)| full[i * n + j])
            .collect();
        let m0 = (1..n).map(|i| full[i * n]).collect();
        let [a0, a1] = p.grasp.angle;
        Ok(Self {
            n_wp,
            nx: NQ * (n_wp - 1),
            q0: p.q_start,
            lower: kin.lower(),
            upper: kin.upper(),
            ee,
            links,
            obstacles: p.obstacles.clone(),
            ctol: p.clearance_tolerance,
            pg: Vector3::from(p.grasp.position),
            a_g: rg.column(ia).into_owned(),
            z_g: rg.column(iz).into_owned(),
            e_align: unit(ia),
            e_approach: unit(iz),
            rho: (2.0 * (1.0 - p.grasp.align_tolerance.cos())).sqrt(),
            cos_align: p.grasp.align_tolerance.cos(),
            cos_lo: a1.cos(),
            cos_hi: a0.cos(),
            has_upper: a0 > 0.0,
            pos_tol: p.grasp.position_tolerance,
            m,
            m0,
        })
    }

    /// Number of collision rows (N−1)·links·obstacles.
    pub fn n_coll(&self) -> usize {
        (self.n_wp - 1) * self.links.len() * self.obstacles.len()
    }

    /// Collision link frames and radii.
    pub fn links(&self) -> &[(usize, f64)] {
        &self.links
    }

    /// End-effector frame index.
    pub fn ee_frame(&self) -> usize {
        self.ee
    }

    /// Minimum distance of collision pair (link `l`, obstacle `k`).
    fn dmin(&self, l: usize, k: usize) -> f64 {
        self.links[l].1 + self.obstacles[k].radius + self.ctol
    }

    /// An empty linearization of the right sizes.
    pub fn alloc_lin(&self) -> Linearization {
        Linearization {
            f: 0.0,
            grad: vec![0.0; self.nx],
            coll: vec![Row::default(); self.n_coll()],
            pos: [Row::default(); 3],
            approach: Row::default(),
            align_v: Vector3::zeros(),
            align_j: Jac3::zeros(),
            ee_p: Vector3::zeros(),
            ee_r: Matrix3::identity(),
            link_j: vec![Jac3::zeros(); (self.n_wp - 1) * self.links.len()],
            link_w: vec![Jac3::zeros(); (self.n_wp - 1) * self.links.len()],
            coll_u: vec![(Vector3::zeros(), 1.0); self.n_coll()],
            ee_j: Jac3::zeros(),
            ee_w: Jac3::zeros(),
            approach_j: Jac3::zeros(),
        }
    }

    /// Waypoint t (0..N−1) of x.
    pub fn q_of<'a>(&'a self, x: &'a [f64], t: usize) -> &'a [f64] {
        if t == 0 {
            &self.q0
        } else {
            &x[NQ * (t - 1)..NQ * t]
        }
    }

    /// Cost only.
    pub fn cost(&self, x: &[f64]) -> f64 {
        let n = self.n_wp;
        let mut f = 0.0;
        for t in 0..n {
            let qm = self.q_of(x, t.saturating_sub(1));
            let qc = self.q_of(x, t);
            let qp = self.q_of(x, (t + 1).min(n - 1));
            for j in 0..NQ {
                let a = qm[j] - 2.0 * qc[j] + qp[j];
                f += 0.5 * a * a;
            }
        }
        f
    }

    /// Evaluates values and derivatives at x into `lin`.
    pub fn linearize(&self, kin: &mut impl Kinematics, x: &[f64], lin: &mut Linearization) {
        let n = self.n_wp;
        lin.f = self.cost(x);
        // gradient: (M ⊗ I) x + m0 ⊗ q_0
        for i in 0..n - 1 {
            for j in 0..NQ {
                let mut g = self.m0[i] * self.q0[j];
                for k in 0..n - 1 {
                    g += self.m[i * (n - 1) + k] * x[NQ * k + j];
                }
                lin.grad[NQ * i + j] = g;
            }
        }
        let mut q: Config = [0.0; NQ];
        let mut p = Vector3::zeros();
        let mut jac = Jac3::zeros();
        let mut r = 0;
        for t in 1..n {
            q.copy_from_slice(self.q_of(x, t));
            kin.update(&q);
            for l in 0..self.links.len() {
                kin.point(self.links[l].0, &mut p, &mut jac);
                let li = (t - 1) * self.links.len() + l;
                lin.link_j[li] = jac;
                kin.joint_axes(self.links[l].0, &mut lin.link_w[li]);
                for (k, o) in self.obstacles.iter().enumerate() {
                    let dv = p - Vector3::from(o.center);
                    let dist = dv.norm().max(1e-12);
                    let u = dv / dist;
                    lin.coll_u[r] = (u, dist);
                    let row = &mut lin.coll[r];
                    row.t = t;
                    row.val = dist - self.dmin(l, k);
                    let gr = jac.tr_mul(&u);
                    row.grad.copy_from_slice(gr.as_slice());
                    r += 1;
                }
            }
            if t == n - 1 {
                kin.point(self.ee, &mut p, &mut jac);
                lin.ee_j = jac;
                kin.joint_axes(self.ee, &mut lin.ee_w);
                lin.ee_p = p;
                lin.ee_r = kin.rotation(self.ee);
                for i in 0..3 {
                    lin.pos[i].t = t;
                    lin.pos[i].val = p[i] - self.pg[i];
                    for j in 0..NQ {
                        lin.pos[i].grad[j] = jac[(i, j)];
                    }
                }
                let mut e = Vector3::zeros();
                kin.axis(self.ee, &self.e_approach, &mut e, &mut jac);
                lin.approach.t = t;
                lin.approach.val = e.dot(&self.z_g);
                let gr = jac.tr_mul(&self.z_g);
                lin.approach.grad.copy_from_slice(gr.as_slice());
                lin.approach_j = jac;
                kin.axis(self.ee, &self.e_align, &mut e, &mut lin.align_j);
                lin.align_v = e - self.a_g;
            }
        }
    }

    /// Constraint part of the Lagrangian Hessian, Σ z_row ∇²(row function), per waypoint
    /// block (row-major 9×9), from the analytic second derivatives of serial-chain
    /// kinematics: ∂²p/∂q_i∂q_j = w_{min(i,j)} × J_{max(i,j)} and likewise for a frame axis
    /// (joint indices in chain order, as in the planner's joint order). With `project`, each
    /// block is projected onto the PSD cone (negative eigenvalues clipped) so the QP stays
    /// convex (after convexifying it by `project`'s term); the exact cost Hessian is added
    /// by the QP.
    pub fn constraint_hessian(
        &self,
        lin: &Linearization,
        z: &Multipliers,
        project: Option<&Convexification>,
        blocks: &mut [[f64; 81]],
    ) {
        let nl = self.links.len();
        let nb = self.n_wp - 1;
        let mut h = nalgebra::SMatrix::<f64, NQ, NQ>::zeros();
        for (t1, blk) in blocks.iter_mut().enumerate().take(nb) {
            h.fill(0.0);
            let t = t1 + 1;
            for l in 0..nl {
                let li = t1 * nl + l;
                let mut lam = Vector3::zeros();
                let j = &lin.link_j[li];
                for k in 0..self.obstacles.len() {
                    let r = (t1 * nl + l) * self.obstacles.len() + k;
                    let zr = z.coll[r];
                    if zr == 0.0 {
                        continue;
                    }
                    let (u, dist) = lin.coll_u[r];
                    // row is −∇g: contribution −z ∇²g, ∇²g = Σ u_k ∇²p_k + Jᵀ(I − uuᵀ)J / dist
                    lam -= u * zr;
                    let pj = j - u * (u.transpose() * j);
                    h -= (j.transpose() * pj) * (zr / dist);
                }
                add_second(&mut h, &lin.link_w[li], j, &lam);
            }
            if t == nb {
                let mut lp = Vector3::zeros();
                for i in 0..3 {
                    lp[i] = z.pos[i].0 - z.pos[i].1;
                }
                add_second(&mut h, &lin.ee_w, &lin.ee_j, &lp);
                let lz = self.z_g * (z.approach.1 - z.approach.0);
                add_second(&mut h, &lin.ee_w, &lin.approach_j, &lz);
                let lx = -Vector3::new(z.align[0], z.align[1], z.align[2]);
                add_second(&mut h, &lin.ee_w, &lin.align_j, &lx);
            }
            if let Some(cvx) = project {
                // convexify first by σ·Σ aaᵀ over the block's equality-like and active rows
                // (augmented-Lagrangian term): constant on the linearized equalities, so
                // it leaves the QP step there unchanged, and it lifts the negative curvature
                // that lies in their range instead of clipping it (clipping it made the
                // SQP converge only linearly)
                let sigma = cvx.sigma;
                if sigma > 0.0 {
                    let mut zmax = 1.0f64;
                    if cvx.collision_rows {
                        for v in z.coll {
                            zmax = zmax.max(v.abs());
                        }
                    }
                    for i in 0..3 {
                        zmax = zmax.max(z.pos[i].0.abs()).max(z.pos[i].1.abs());
                        zmax = zmax.max(z.align[i].abs());
                    }
                    let sg = sigma * zmax.min(cvx.cap);
                    let thr = 1e-6 * zmax;
                    let mut add_row = |g: &[f64], w: f64| {
                        for i in 0..NQ {
                            for k in 0..NQ {
                                h[(i, k)] += w * g[i] * g[k];
                            }
                        }
                    };
                    if t == nb {
                        let mut g = [0.0; NQ];
                        for i in 0..3 {
                            for j in 0..NQ {
                                g[j] = lin.ee_j[(i, j)];
                            }
                            add_row(&g, sg);
                            for j in 0..NQ {
                                g[j] = lin.align_j[(i, j)];
                            }
                            add_row(&g, sg);
                        }
                        if cvx.collision_rows && z.approach.0.abs() + z.approach.1.abs() > thr {
                            add_row(&lin.approach.grad, sg);
                        }
                    }
                    for l in 0..nl {
                        for k in 0..self.obstacles.len() {
                            let r = (t1 * nl + l) * self.obstacles.len() + k;
                            if cvx.collision_rows && z.coll[r].abs() > thr {
                                add_row(&lin.coll[r].grad, sg);
                            }
                        }
                    }
                }
                let e = h.symmetric_eigen();
                let mut d = e.eigenvalues;
                for v in d.iter_mut() {
                    *v = v.max(0.0);
                }
                h = e.eigenvectors
                    * nalgebra::SMatrix::<f64, NQ, NQ>::from_diagonal(&d)
                    * e.eigenvectors.transpose();
            }
            for i in 0..NQ {
                for k in 0..NQ {
                    blk[i * NQ + k] = 0.5 * (h[(i, k)] + h[(k, i)]);
                }
            }
        }
    }

    /// ℓ1 constraint violation in the units the SQP model uses (ball form for alignment).
    pub fn l1_violation(&self, lin: &Linearization) -> f64 {
        let mut v = 0.0;
        for row in &lin.coll {
            v += (-row.val).max(0.0);
        }
        for row in &lin.pos {
            v += (row.val.abs() - self.pos_tol).max(0.0);
        }
        v += (self.cos_lo - lin.approach.val).max(0.0);
        if self.has_upper {
            v += (lin.approach.val - self.cos_hi).max(0.0);
        }
        v += (lin.align_v.norm() - self.rho).max(0.0);
        v
    }

    /// Max violation in the solution format's units (as the independent checker defines it),
    /// with the constraint that attains it. Joint limits and q_0 are checked on the full q.
    pub fn max_violation(&self, x: &[f64], lin: &Linearization) -> (f64, Constraint) {
        let mut worst = (0.0, Constraint::Start);
        let mut upd = |v: f64, c: Constraint| {
            if v > worst.0 {
                worst = (v, c);
            }
        };
        for t in 0..self.n_wp {
            let q = self.q_of(x, t);
            for j in 0..NQ {
                upd(
                    (self.lower[j] - q[j]).max(q[j] - self.upper[j]),
                    Constraint::JointLimit { t, j },
                );
            }
        }
        for (i, row) in lin.pos.iter().enumerate() {
            upd(row.val.abs() - self.pos_tol, Constraint::Position(i));
        }
        // x_ee·a_g = 1 − ½‖x_ee − a_g‖² (unit vectors)
        upd(
            self.cos_align - (1.0 - 0.5 * lin.align_v.norm_squared()),
            Constraint::Align,
        );
        let c = lin.approach.val;
        upd((self.cos_lo - c).max(c - self.cos_hi), Constraint::Approach);
        let per_t = self.links.len() * self.obstacles.len();
        for (r, row) in lin.coll.iter().enumerate() {
            let within = r % per_t.max(1);
            upd(
                -row.val,
                Constraint::Collision {
                    t: row.t,
                    link: within / self.obstacles.len(),
                    obstacle: within % self.obstacles.len(),
                },
            );
        }
        worst
    }

    /// Full waypoint list q_0..q_{N−1} from x.
    pub fn waypoints(&self, x: &[f64]) -> Vec<Config> {
        (0..self.n_wp)
            .map(|t| {
                let mut q = [0.0; NQ];
                q.copy_from_slice(self.q_of(x, t));
                q
            })
            .collect()
    }
}

/// How [`GraspNlp::constraint_hessian`] convexifies a block before projecting it onto the
/// PSD cone: it adds the augmented-Lagrangian term σ'·Σ aaᵀ over the block's equality-like
/// rows (grasp position and alignment; with `collision_rows` also the active collision and
/// approach rows), σ' = `sigma` · min(max(1, max |z|), `cap`). A field of
/// [`SqpSettings`](crate::sqp::SqpSettings).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Convexification {
    /// σ (0: off, blocks are only clipped).
    pub sigma: f64,
    /// Cap on the multiplier scale that multiplies σ.
    pub cap: f64,
    /// Also add the active collision and approach rows (made blocked singles slower).
    pub collision_rows: bool,
}

impl Default for Convexification {
    fn default() -> Self {
        Self {
            sigma: 3.0,
            cap: 10.0,
            collision_rows: false,
        }
    }
}

/// h += Σ_k λ_k ∇²y_k for a point or axis y with Jacobian `j` and joint axes `w`:
/// (∇²y_k)_ij = (w_{min(i,j)} × j_{max(i,j)})_k.
fn add_second(h: &mut nalgebra::SMatrix<f64, NQ, NQ>, w: &Jac3, j: &Jac3, lam: &Vector3<f64>) {
    for a in 0..NQ {
        let wa = w.column(a);
        if wa.iter().all(|v| *v == 0.0) {
            continue;
        }
        for b in a..NQ {
            let v = lam.dot(&wa.cross(&j.column(b)));
            h[(a, b)] += v;
            if b != a {
                h[(b, a)] += v;
            }
        }
    }
}
