//! Seeded random scenes for benchmarks and behaviour tests: states, reachable goals and
//! obstacles placed near the straight tool-to-goal path (the golden files' recipe), plus
//! a kinematic double-integrator rollout.

use nalgebra::{SVector, Vector3};
use rand::Rng;
use rgf_controller::fabrics::{
    Command, Fabric, FabricData, Goal, LeafId, Obstacle, Shape, State, StepError,
};
use rgf_controller::kinematics::{self, Data};
use rgf_controller::model::Model;

/// A random configuration: base in [-1, 1]² × [-π, π], arm joints in 90 % of their range.
pub fn random_q<const N: usize>(model: &Model<N>, rng: &mut impl Rng) -> SVector<f64, N> {
    SVector::from_fn(|i, _| match i {
        0 | 1 => rng.random_range(-1.0..1.0),
        2 => rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        _ => rng.random_range(model.lower()[i] * 0.9..model.upper()[i] * 0.9),
    })
}

/// A goal at distance ρ ∈ [0.5, 1.5] from the base, height z ∈ [0.3, 0.9] (golden recipe).
pub fn random_goal<const N: usize>(q: &SVector<f64, N>, rng: &mut impl Rng) -> Vector3<f64> {
    let rho = rng.random_range(0.5..1.5);
    let th = rng.random_range(0.0..std::f64::consts::TAU);
    Vector3::new(
        q[0] + rho * th.cos(),
        q[1] + rho * th.sin(),
        rng.random_range(0.3..0.9),
    )
}

/// A sphere obstacle at `c` of radius `r` if it is at least `margin` clear of every robot
/// sphere in `data` and 0.1 m clear of `goal`.
fn placed<const N: usize>(
    model: &Model<N>,
    data: &Data<N>,
    c: Vector3<f64>,
    r: f64,
    goal: &Vector3<f64>,
    margin: f64,
) -> Option<Obstacle> {
    let clear_robot = model
        .spheres()
        .iter()
        .enumerate()
        .all(|(i, s)| (data.spheres[i].p - c).norm() - r - s.radius >= margin);
    (clear_robot && (goal - c).norm() >= r + 0.1).then(|| {
        Obstacle::fixed(Shape::Sphere {
            center: c,
            radius: r,
        })
    })
}

/// `k` spheres near the straight path from the tool to `goal` (c = p_tool + t(goal −
/// p_tool) + noise, r ∈ [0.05, 0.3]), each at least `margin` clear of every robot sphere
/// at `q` and of the goal. Gives up on a sphere after 300 tries.
pub fn obstacles_near_path<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &SVector<f64, N>,
    goal: &Vector3<f64>,
    k: usize,
    margin: f64,
    rng: &mut impl Rng,
) -> Vec<Obstacle> {
    kinematics::forward(model, data, q, &SVector::zeros());
    kinematics::spheres(model, data);
    let tool = *data.frame_position(model.ee_frame());
    let mut out = Vec::with_capacity(k);
    'outer: for _ in 0..k {
        for _ in 0..300 {
            let t: f64 = rng.random_range(0.15..0.85);
            let noise = Vector3::from_fn(|_, _| gauss(rng) * 0.08);
            let c = tool + (goal - tool) * t + noise;
            let r = rng.random_range(0.05..0.3);
            if let Some(o) = placed(model, data, c, r, goal, margin) {
                out.push(o);
                continue 'outer;
            }
        }
    }
    out
}

fn gauss(rng: &mut impl Rng) -> f64 {
    // Box–Muller.
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// One explicit-Euler step of the kinematic double integrator driven by the command's
/// velocity (q ← q + dt v, q̇ ← v).
pub fn integrate<const N: usize>(state: &mut State<N>, cmd: &Command<N>, dt: f64) {
    state.q += cmd.velocity * dt;
    state.qd = cmd.velocity;
}

/// Outcome of a closed-loop run.
#[derive(Debug, Clone, Copy)]
pub struct RunResult {
    /// Time at which the tool first came within `tol` of the goal (s).
    pub reached_at: Option<f64>,
    /// Final tool-to-goal distance (m).
    pub final_error: f64,
    /// Smallest clearance seen (m).
    pub min_clearance: f64,
    /// The leaf that had it.
    pub min_leaf: LeafId,
    /// Final ‖q̇‖.
    pub final_speed: f64,
    /// Whether a position ever left the joint limits.
    pub left_limits: bool,
    /// First step error, if any.
    pub error: Option<StepError>,
}

/// Runs the fabric in closed loop on the double integrator for `duration` seconds.
#[allow(clippy::too_many_arguments)]
pub fn run<const N: usize>(
    model: &Model<N>,
    fabric: &Fabric,
    data: &mut FabricData<N>,
    q0: SVector<f64, N>,
    goal_pos: Vector3<f64>,
    goal: &Goal,
    obstacles: &[Obstacle],
    dt: f64,
    duration: f64,
    tol: f64,
) -> RunResult {
    let mut st = State {
        q: q0,
        qd: SVector::zeros(),
    };
    let mut res = RunResult {
        reached_at: None,
        final_error: f64::INFINITY,
        min_clearance: f64::INFINITY,
        min_leaf: LeafId::None,
        final_speed: 0.0,
        left_limits: false,
        error: None,
    };
    let steps = (duration / dt).round() as usize;
    for k in 0..steps {
        match fabric.step(model, data, &st, goal, obstacles, dt) {
            Ok(c) => integrate(&mut st, &c, dt),
            Err(e) => {
                res.error = Some(e);
                break;
            }
        }
        if data.report.min_clearance < res.min_clearance {
            res.min_clearance = data.report.min_clearance;
            res.min_leaf = data.report.min_leaf;
        }
        let err = (data.kin.frame_position(model.ee_frame()) - goal_pos).norm();
        res.final_error = err;
        if err < tol && res.reached_at.is_none() {
            res.reached_at = Some(k as f64 * dt);
        }
        for i in 0..N {
            if st.q[i] < model.lower()[i] || st.q[i] > model.upper()[i] {
                res.left_limits = true;
            }
        }
    }
    res.final_speed = st.qd.norm();
    res
}

/// Smallest clearance (m) over the model's self-collision sphere pairs at `q`
/// (∞ without pairs). Leaves `data` at (q, 0).
pub fn self_clearance<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &SVector<f64, N>,
) -> f64 {
    kinematics::forward(model, data, q, &SVector::zeros());
    kinematics::spheres(model, data);
    let s = model.spheres();
    model
        .self_pairs()
        .iter()
        .map(|&(a, b)| {
            let (a, b) = (a as usize, b as usize);
            (data.spheres[a].p - data.spheres[b].p).norm() - s[a].radius - s[b].radius
        })
        .fold(f64::INFINITY, f64::min)
}

/// A [`random_q`] whose self-collision clearance is at least `margin` (m); gives up after
/// 10 000 draws and returns the last one.
pub fn random_free_q<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    margin: f64,
    rng: &mut impl Rng,
) -> SVector<f64, N> {
    let mut q = random_q(model, rng);
    for _ in 0..10_000 {
        if self_clearance(model, data, &q) >= margin {
            break;
        }
        q = random_q(model, rng);
    }
    q
}

/// `k` spheres (r ∈ [0.05, 0.3]) scattered around the robot: half near the tool-to-goal
/// path ([`obstacles_near_path`]), the rest uniformly in the box ±1.5 m around the base,
/// z ∈ [0, 1.5] m; each at least `margin` clear of every robot sphere at `q` and of the
/// goal. Gives up on a sphere after 300 tries (may return fewer than `k`).
#[allow(clippy::too_many_arguments)]
pub fn obstacles_around<const N: usize>(
    model: &Model<N>,
    data: &mut Data<N>,
    q: &SVector<f64, N>,
    goal: &Vector3<f64>,
    k: usize,
    margin: f64,
    rng: &mut impl Rng,
) -> Vec<Obstacle> {
    let mut out = obstacles_near_path(model, data, q, goal, k / 2, margin, rng);
    // `data` holds the spheres at q from the call above.
    'outer: while out.len() < k {
        for _ in 0..300 {
            let c = Vector3::new(
                q[0] + rng.random_range(-1.5..1.5),
                q[1] + rng.random_range(-1.5..1.5),
                rng.random_range(0.0..1.5),
            );
            let r = rng.random_range(0.05..0.3);
            if let Some(o) = placed(model, data, c, r, goal, margin) {
                out.push(o);
                continue 'outer;
            }
        }
        break;
    }
    out
}
