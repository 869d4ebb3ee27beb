//! Witness grasps: proof that a scene's grasp can be reached at all, found without the
//! planner. For a robot and its object, a witness is a configuration `q` (base x, y, yaw and
//! the six arm joints, inside the model's joint limits) in which
//!
//! - the tool frame is at the grasp point, its x axis along the candidate's free axis, and
//!   its approach axis turned about that free axis by an angle inside the candidate's
//!   interval (the simulator's success test, `sim/score.rs`), and
//! - every collision sphere of the robot model keeps [`MARGIN_M`] from every exact shape of
//!   the scene's world at the end of the run (tables, static spheres, people where they
//!   stop), from the other robots where they start and from the other robots' witnesses
//!   (every robot can be at its grasp at once), and no self-collision pair overlaps.
//!
//! It is found by sampled inverse kinematics: a base placement drawn behind the grasp along
//! the drawn approach direction and a random arm posture, then damped least squares on the
//! controller's kinematics (position and the two axes; 9 residuals in 9 joints), then the
//! clearance check above. The planner's NLP, its start points and its collision model are
//! not used, so a witness says nothing about what the planner finds — only that a grasp
//! exists.

use super::scenario::{Scene, SceneObject};
use super::world::World;
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rgf_controller::kinematics::{self, AxisKin, Data, PointKin};
use rgf_controller::model::Model;

/// Clearance every sphere of a witness keeps from the world's shapes (m).
pub const MARGIN_M: f64 = 0.01;
/// Sampled starts per robot before it is declared to have no witness.
pub const TRIES: usize = 80;
/// Damped-least-squares iterations per start.
const ITERS: usize = 120;
/// Converged: tool within 1 mm of the grasp point, each axis within 2e-3 (about 0.1°).
const TOL_P: f64 = 1e-3;
const TOL_AXIS: f64 = 2e-3;

/// Sampling times of the start check: every robot's start must be clear of the world at
/// each of them (a pacing person must not walk through a robot that has not moved yet).
const START_CHECK_DT_S: f64 = 0.1;

/// Every robot's witness in `scene` (in robot order), or `None` when a robot starts in
/// contact (its spheres, at its start with its arm at `arm0` unless the scene gives one,
/// against the world at any time of the run, or against another robot's) or has no
/// witness clear of the others.
pub fn for_scene(
    model: &Model<9>,
    scene: &Scene,
    arm0: [f64; 6],
    rng: &mut ChaCha8Rng,
) -> Option<Vec<[f64; 9]>> {
    let steps = (scene.duration_s / START_CHECK_DT_S).ceil() as usize;
    let worlds: Vec<World> = (0..=steps)
        .map(|k| World::at(scene, (k as f64 * START_CHECK_DT_S).min(scene.duration_s)))
        .collect();
    let end = World::at(scene, scene.duration_s);
    let mut data = Data::new(model);
    let bases: Vec<Vec<(Vector3<f64>, f64)>> = scene
        .robots
        .iter()
        .map(|r| start_spheres(model, &mut data, r.start, r.arm.unwrap_or(arm0)))
        .collect();
    for (i, b) in bases.iter().enumerate() {
        let clear_of_world = b
            .iter()
            .all(|s| worlds.iter().all(|w| clearance(w, s) > MARGIN_M));
        let others: Vec<&[(Vector3<f64>, f64)]> = bases
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, o)| o.as_slice())
            .collect();
        if !(clear_of_world && apart(b, &others)) {
            return None;
        }
    }
    let mut witnesses: Vec<[f64; 9]> = Vec::with_capacity(scene.robots.len());
    let mut placed: Vec<Vec<(Vector3<f64>, f64)>> = Vec::with_capacity(scene.robots.len());
    for (i, r) in scene.robots.iter().enumerate() {
        // The others where they start (those after this one) or at their witness (before).
        let mut others: Vec<&[(Vector3<f64>, f64)]> = placed.iter().map(|p| p.as_slice()).collect();
        others.extend(bases[i + 1..].iter().map(|b| b.as_slice()));
        let o = &scene.objects[r.object];
        let w = find(model, &mut data, &end, &others, o, rng)?;
        placed.push(spheres_at(model, &mut data, &SVector::from(w)));
        witnesses.push(w);
    }
    Some(witnesses)
}

/// Every sphere of `a` keeps [`MARGIN_M`] from every sphere of each of `others`.
fn apart(a: &[(Vector3<f64>, f64)], others: &[&[(Vector3<f64>, f64)]]) -> bool {
    others.iter().all(|o| {
        a.iter()
            .all(|s| o.iter().all(|t| (s.0 - t.0).norm() - s.1 - t.1 > MARGIN_M))
    })
}

/// Every collision sphere (world centre, radius) with the base at `start` and the arm at
/// `arm`.
fn start_spheres(
    model: &Model<9>,
    data: &mut Data<9>,
    start: [f64; 3],
    arm: [f64; 6],
) -> Vec<(Vector3<f64>, f64)> {
    let mut q = SVector::<f64, 9>::zeros();
    q.fixed_rows_mut::<3>(0).copy_from_slice(&start);
    q.fixed_rows_mut::<6>(3).copy_from_slice(&arm);
    spheres_at(model, data, &q)
}

/// Every collision sphere (world centre, radius) at `q`.
fn spheres_at(
    model: &Model<9>,
    data: &mut Data<9>,
    q: &SVector<f64, 9>,
) -> Vec<(Vector3<f64>, f64)> {
    kinematics::forward(model, data, q, &SVector::zeros());
    kinematics::spheres(model, data);
    model
        .spheres()
        .iter()
        .enumerate()
        .map(|(i, s)| (data.spheres[i].p, s.radius))
        .collect()
}

/// Smallest surface clearance of sphere `s` to the world's shapes (m).
fn clearance(world: &World, s: &(Vector3<f64>, f64)) -> f64 {
    world
        .obstacles()
        .map(|o| o.shape.surface_distance(&s.0) - s.1)
        .fold(f64::INFINITY, f64::min)
}

/// The tool rotation of the candidate turned by `theta` about its free (x) axis.
fn target_rotation(object: &SceneObject, theta: f64) -> Matrix3<f64> {
    object.rotation * Rotation3::from_axis_angle(&Vector3::x_axis(), theta).matrix()
}

/// One witness for `object` clear of `world` and of the robots `others` (their spheres),
/// or `None` after [`TRIES`] starts.
pub fn find(
    model: &Model<9>,
    data: &mut Data<9>,
    world: &World,
    others: &[&[(Vector3<f64>, f64)]],
    object: &SceneObject,
    rng: &mut ChaCha8Rng,
) -> Option<[f64; 9]> {
    let (lo, hi) = (model.lower(), model.upper());
    for _ in 0..TRIES {
        let [a0, a1] = object.angle;
        let theta = if a1 > a0 {
            rng.random_range(a0..a1)
        } else {
            a0
        };
        let theta = if rng.random_bool(0.5) { theta } else { -theta };
        let goal = target_rotation(object, theta);
        let u = goal.column(2);
        let h = Vector3::new(u.x, u.y, 0.0)
            .try_normalize(1e-6)
            .unwrap_or_else(|| Vector3::new(1.0, 0.0, 0.0));
        let back = rng.random_range(0.45..0.85);
        let side = rng.random_range(-0.25..0.25);
        let p = object.position - h * back + Vector3::new(-h.y, h.x, 0.0) * side;
        let mut q = SVector::<f64, 9>::zeros();
        q[0] = p.x;
        q[1] = p.y;
        q[2] = h.y.atan2(h.x) + rng.random_range(-0.6..0.6);
        for k in 3..9 {
            // The middle 80 % of a finite range; a continuous joint anywhere on the circle.
            let (l, u) = if lo[k].is_finite() && hi[k].is_finite() {
                (lo[k] + 0.1 * (hi[k] - lo[k]), hi[k] - 0.1 * (hi[k] - lo[k]))
            } else {
                (-std::f64::consts::PI, std::f64::consts::PI)
            };
            q[k] = if u > l { rng.random_range(l..u) } else { l };
        }
        if let Some(q) = solve(model, data, q, &object.position, &goal) {
            if clear(model, data, world, &q) && apart(&spheres_at(model, data, &q), others) {
                return Some(q.into());
            }
        }
    }
    None
}

/// Damped least squares from `q` to the tool at `p_goal` with its x and z axes as
/// `r_goal`'s; `None` when it does not converge.
fn solve(
    model: &Model<9>,
    data: &mut Data<9>,
    mut q: SVector<f64, 9>,
    p_goal: &Vector3<f64>,
    r_goal: &Matrix3<f64>,
) -> Option<SVector<f64, 9>> {
    let ee = model.ee_frame();
    let (lo, hi) = (model.lower(), model.upper());
    let (mut pk, mut xk, mut zk) = (
        PointKin::<9>::default(),
        AxisKin::<9>::default(),
        AxisKin::<9>::default(),
    );
    let (x_goal, z_goal) = (r_goal.column(0).into_owned(), r_goal.column(2).into_owned());
    for _ in 0..ITERS {
        kinematics::forward(model, data, &q, &SVector::zeros());
        kinematics::point(model, data, ee, &Vector3::zeros(), &mut pk);
        kinematics::axis(model, data, ee, &Vector3::x(), &mut xk);
        kinematics::axis(model, data, ee, &Vector3::z(), &mut zk);
        let (ep, ex, ez) = (p_goal - pk.p, x_goal - xk.e, z_goal - zk.e);
        if ep.norm() < TOL_P && ex.norm() < TOL_AXIS && ez.norm() < TOL_AXIS {
            return Some(q);
        }
        let mut r = SVector::<f64, 9>::zeros();
        let mut j = SMatrix::<f64, 9, 9>::zeros();
        for (row, (e, jac)) in [(ep, &pk.j), (ex, &xk.j), (ez, &zk.j)]
            .into_iter()
            .enumerate()
        {
            r.fixed_rows_mut::<3>(3 * row).copy_from(&e);
            j.fixed_rows_mut::<3>(3 * row).copy_from(jac);
        }
        let damped = j * j.transpose() + SMatrix::<f64, 9, 9>::identity() * 0.05f64.powi(2);
        let dq = j.transpose() * damped.lu().solve(&r)?;
        let step = dq.norm();
        let dq = if step > 0.3 { dq * (0.3 / step) } else { dq };
        q += dq;
        for k in 0..9 {
            q[k] = q[k].clamp(lo[k], hi[k]);
        }
    }
    None
}

/// Every sphere keeps [`MARGIN_M`] from the world and no self pair overlaps, at `q`.
fn clear(model: &Model<9>, data: &mut Data<9>, world: &World, q: &SVector<f64, 9>) -> bool {
    kinematics::forward(model, data, q, &SVector::zeros());
    kinematics::spheres(model, data);
    let spheres = model.spheres();
    let world_ok = spheres
        .iter()
        .enumerate()
        .all(|(i, s)| clearance(world, &(data.spheres[i].p, s.radius)) > MARGIN_M);
    let self_ok = model.self_pairs().iter().all(|&(a, b)| {
        let (a, b) = (a as usize, b as usize);
        (data.spheres[a].p - data.spheres[b].p).norm() > spheres[a].radius + spheres[b].radius
    });
    world_ok && self_ok
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scenario::Scenario;
    use rand::SeedableRng;
    use std::path::Path;

    fn model() -> Model<9> {
        let p = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/robot.toml");
        Model::load(Path::new(p)).unwrap()
    }

    fn scene(text: &str) -> Scene {
        Scenario::from_toml_str(text, "test.toml")
            .unwrap()
            .instantiate(1)
    }

    /// hal.toml's mock arm start.
    const ARM0: [f64; 6] = [0.0, -0.28, 1.3, 0.0, 0.0, 0.0];

    const TABLE: &str = r#"
        [[table]]
        center = [0.0, 0.0]
        size = [1.2, 0.7]
        height = 0.42
        [[robot]]
        namespace = "r1"
        start = [0.0, -1.3, 1.5707963267948966]
        object = "o"
    "#;

    /// A witness is a grasp: checked with an independent pass of the kinematics (the
    /// frame's pose from `forward`, not the solver's Jacobian path) and the clearance
    /// recomputed sphere by sphere against the table box by brute force.
    #[test]
    fn a_witness_is_a_clear_grasp() {
        let text = format!(
            "{TABLE}\n[[object]]\nname = \"o\"\nposition = [0.0, -0.2, 0.55]\napproach = [0.0, 1.0, 0.0]\nfree_axis = [0.0, 0.0, 1.0]\nangle = [0.0, 1.0]\n"
        );
        let sc = scene(&text);
        let m = model();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let w = for_scene(&m, &sc, ARM0, &mut rng).expect("a near-edge object has a witness");
        let q = SVector::<f64, 9>::from(w[0]);
        let mut d = Data::new(&m);
        kinematics::forward(&m, &mut d, &q, &SVector::zeros());
        kinematics::spheres(&m, &mut d);
        let (p, r) = (
            *d.frame_position(m.ee_frame()),
            *d.frame_rotation(m.ee_frame()),
        );
        let o = &sc.objects[0];
        assert!((p - o.position).norm() < 2e-3, "tool {p} vs {}", o.position);
        assert!(r.column(0).dot(&o.rotation.column(0)) > 1.0 - 1e-5);
        let theta = r
            .column(2)
            .dot(&o.rotation.column(2))
            .clamp(-1.0, 1.0)
            .acos();
        assert!(theta <= 1.0 + 3e-3, "approach angle {theta}");
        for k in 0..9 {
            assert!(q[k] >= m.lower()[k] - 1e-12 && q[k] <= m.upper()[k] + 1e-12);
        }
        // The table: centre (0, 0, 0.21), half extents (0.6, 0.35, 0.21), axis-aligned.
        let (c, h) = (Vector3::new(0.0, 0.0, 0.21), Vector3::new(0.6, 0.35, 0.21));
        for (i, s) in m.spheres().iter().enumerate() {
            let x = d.spheres[i].p - c;
            let out = Vector3::from_fn(|k, _| (x[k].abs() - h[k]).max(0.0));
            assert!(
                out.norm() - s.radius > MARGIN_M,
                "sphere {i} at {}",
                d.spheres[i].p
            );
        }
    }

    /// The negative case: an object in the middle of a deep table, far out of reach, has
    /// no witness, and neither has one below the table top.
    #[test]
    fn an_unreachable_or_buried_object_has_none() {
        let far = TABLE.replace("size = [1.2, 0.7]", "size = [1.2, 3.0]");
        let text = format!(
            "{far}\n[[object]]\nname = \"o\"\nposition = [0.0, 0.0, 0.55]\napproach = [0.0, 1.0, 0.0]\nfree_axis = [0.0, 0.0, 1.0]\nangle = [0.0, 3.14]\n"
        );
        let m = model();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        assert!(for_scene(&m, &scene(&text), ARM0, &mut rng).is_none());
        let buried = format!(
            "{TABLE}\n[[object]]\nname = \"o\"\nposition = [0.0, -0.2, 0.30]\napproach = [0.0, 1.0, 0.0]\nfree_axis = [0.0, 0.0, 1.0]\nangle = [0.0, 3.14]\n"
        );
        assert!(for_scene(&m, &scene(&buried), ARM0, &mut rng).is_none());
    }

    /// A robot that starts inside the table is no layout at all.
    #[test]
    fn a_start_in_contact_is_rejected() {
        let text = format!(
            "{}\n[[object]]\nname = \"o\"\nposition = [0.0, -0.2, 0.55]\napproach = [0.0, 1.0, 0.0]\nfree_axis = [0.0, 0.0, 1.0]\n",
            TABLE.replace("start = [0.0, -1.3,", "start = [0.0, -0.5,")
        );
        let m = model();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        assert!(for_scene(&m, &scene(&text), ARM0, &mut rng).is_none());
    }

    const OBJECT: &str = "\n[[object]]\nname = \"o\"\nposition = [0.0, -0.2, 0.55]\napproach = [0.0, 1.0, 0.0]\nfree_axis = [0.0, 0.0, 1.0]\nangle = [0.0, 1.0]\n";

    /// A person who walks through the robot's start at t = 2 s (clear of it at t = 0 and
    /// where they stop) makes the layout no layout; the same person walking 3 m behind it
    /// does not.
    #[test]
    fn a_person_walking_through_the_start_is_rejected() {
        let walk = |y: f64| {
            format!(
                "{TABLE}{OBJECT}\n[[person]]\npath = [[-3.0, {y}], [3.0, {y}]]\nclosed = false\nspeed_mps = 1.5\nradius = 0.25\nheight = 1.7\n"
            )
        };
        let m = model();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        assert!(for_scene(&m, &scene(&walk(-1.3)), ARM0, &mut rng).is_none());
        assert!(for_scene(&m, &scene(&walk(-4.3)), ARM0, &mut rng).is_some());
    }

    /// Two robots reaching for the same grasp point cannot both be there: no witness pair;
    /// two objects a metre apart have one, and the two witnesses keep clear of each other.
    #[test]
    fn witnesses_keep_clear_of_each_other() {
        let two = |x2: f64| {
            let second = OBJECT
                .replace("name = \"o\"", "name = \"p\"")
                .replace("[0.0, -0.2, 0.55]", &format!("[{x2}, -0.2, 0.55]"));
            format!(
                "{TABLE}{OBJECT}{second}\n[[robot]]\nnamespace = \"r2\"\nstart = [{x2}, -2.6, 1.5707963267948966]\nobject = \"p\"\n"
            )
            .replace("size = [1.2, 0.7]", "size = [2.4, 0.7]")
        };
        let m = model();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        assert!(for_scene(&m, &scene(&two(0.0)), ARM0, &mut rng).is_none());
        let sc = scene(&two(1.0));
        let w = for_scene(&m, &sc, ARM0, &mut rng).expect("objects a metre apart");
        let mut d = Data::new(&m);
        let a = spheres_at(&m, &mut d, &SVector::from(w[0]));
        let b = spheres_at(&m, &mut d, &SVector::from(w[1]));
        let gap = a
            .iter()
            .flat_map(|s| b.iter().map(move |t| (s.0 - t.0).norm() - s.1 - t.1))
            .fold(f64::INFINITY, f64::min);
        assert!(gap > MARGIN_M, "witnesses {gap} m apart");
    }
}
