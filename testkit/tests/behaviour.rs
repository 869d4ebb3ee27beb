//! Closed-loop behaviour of the fabric with our tuned defaults (`FabricParams::default()`)
//! on the deploy model (31 spheres, 246 self-collision pairs): a kinematic double
//! integrator at 100 Hz driven by the command's limit-clamped velocity
//! (`scenario::integrate`). Every test runs ≥ 100 seeded cases (ChaCha8) and asserts on
//! every case.
//!
//! Initial states: `scenario::random_free_q` — base in [-1, 1]² × [-π, π], arm joints in
//! 90 % of their range, rejected until every self-collision pair is ≥ 2 cm clear (the
//! chassis spheres overshoot the deck, so many raw draws are not).
//!
//! Goal generator ([`reachable_goal`]), honest by construction: a second random
//! self-collision-free configuration `q_goal` whose base is within ±0.5 m / ±0.5 rad of
//! the start's; the goal is its tool pose (so a collision-free configuration reaching it
//! exists). Draws are rejected when the tool is below 0.3 m or above 1.1 m, or within
//! 0.35 m horizontally of the arm's base axis (poses folded against the body, which are
//! not what an end-effector goal is for); no other filtering.

// The controller's test helpers (repository paths, the deploy model), shared.
#[path = "../../controller/tests/common.rs"]
mod common;

use nalgebra::{Matrix3, SVector, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rgf_controller::fabrics::{Fabric, FabricData, FabricParams, Goal, Obstacle, Shape, State};
use rgf_controller::kinematics;
use rgf_controller::model::Model;
use rgf_testkit::scenario;

const DT: f64 = 0.01;
type V9 = SVector<f64, 9>;

struct Fx {
    model: Model<9>,
    fabric: Fabric,
    data: FabricData<9>,
}

fn fx() -> Fx {
    let model = common::dinova();
    let data = FabricData::new(&model);
    Fx {
        model,
        fabric: Fabric::new(FabricParams::default()).unwrap(),
        data,
    }
}

/// Tool position and rotation at q.
fn tool_pose(f: &mut Fx, q: &V9) -> (Vector3<f64>, Matrix3<f64>) {
    kinematics::forward(&f.model, &mut f.data.kin, q, &V9::zeros());
    let ee = f.model.ee_frame();
    (
        *f.data.kin.frame_position(ee),
        *f.data.kin.frame_rotation(ee),
    )
}

/// Rotation angle between two rotations (rad).
fn angle(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let c = ((a.transpose() * b).trace() - 1.0) / 2.0;
    c.clamp(-1.0, 1.0).acos()
}

/// See the module docs.
fn reachable_goal(f: &mut Fx, q0: &V9, rng: &mut ChaCha8Rng) -> (Vector3<f64>, Matrix3<f64>) {
    reachable_goal_within(f, q0, None, rng)
}

/// As [`reachable_goal`]; with `arm_span` = Some(s) the goal configuration's arm joints
/// are within ±s rad of the start's (clamped to 90 % of the range), not anywhere.
fn reachable_goal_within(
    f: &mut Fx,
    q0: &V9,
    arm_span: Option<f64>,
    rng: &mut ChaCha8Rng,
) -> (Vector3<f64>, Matrix3<f64>) {
    let arm_base = f.model.frame_index("base_link").unwrap();
    loop {
        let mut qg = scenario::random_free_q(&f.model, &mut f.data.kin, 0.02, rng);
        qg[0] = q0[0] + rng.random_range(-0.5..0.5);
        qg[1] = q0[1] + rng.random_range(-0.5..0.5);
        qg[2] = q0[2] + rng.random_range(-0.5..0.5);
        if let Some(s) = arm_span {
            for i in 3..9 {
                let (lo, hi) = (f.model.lower()[i] * 0.9, f.model.upper()[i] * 0.9);
                qg[i] = (q0[i] + rng.random_range(-s..s)).clamp(lo, hi);
            }
        }
        if scenario::self_clearance(&f.model, &mut f.data.kin, &qg) < 0.02 {
            continue;
        }
        let axis = *f.data.kin.frame_position(arm_base);
        let (p, r) = tool_pose(f, &qg);
        let horiz = ((p.x - axis.x).powi(2) + (p.y - axis.y).powi(2)).sqrt();
        if (0.3..=1.1).contains(&p.z) && horiz >= 0.35 {
            return (p, r);
        }
    }
}

fn start(f: &mut Fx, rng: &mut ChaCha8Rng) -> State<9> {
    State {
        q: scenario::random_free_q(&f.model, &mut f.data.kin, 0.02, rng),
        qd: V9::zeros(),
    }
}

/// Per-step trace of one closed-loop run.
struct Trace {
    pos_err: Vec<f64>,
    rot_err: Vec<f64>,
    min_clearance: f64,
    final_speed: f64,
    in_limits: bool,
}

fn run(
    f: &mut Fx,
    mut st: State<9>,
    goal: &Goal,
    target: (Vector3<f64>, Option<Matrix3<f64>>),
    obstacles: &[Obstacle],
    seconds: f64,
) -> Trace {
    let mut t = Trace {
        pos_err: vec![],
        rot_err: vec![],
        min_clearance: f64::INFINITY,
        final_speed: 0.0,
        in_limits: true,
    };
    let ee = f.model.ee_frame();
    for _ in 0..(seconds / DT).round() as usize {
        let cmd = f
            .fabric
            .step(&f.model, &mut f.data, &st, goal, obstacles, DT)
            .expect("step succeeds");
        scenario::integrate(&mut st, &cmd, DT);
        t.min_clearance = t.min_clearance.min(f.data.report.min_clearance);
        // Error at the new state (the step's kinematics are of the old one).
        kinematics::forward(&f.model, &mut f.data.kin, &st.q, &st.qd);
        t.pos_err
            .push((f.data.kin.frame_position(ee) - target.0).norm());
        if let Some(r) = &target.1 {
            t.rot_err.push(angle(f.data.kin.frame_rotation(ee), r));
        }
        for i in 0..9 {
            if st.q[i] < f.model.lower()[i] || st.q[i] > f.model.upper()[i] {
                t.in_limits = false;
            }
        }
    }
    t.final_speed = st.qd.norm();
    t
}

/// Whether an error signal, after first coming within `near`, never rises more than
/// `slack` above its running minimum.
fn monotone_after(err: &[f64], near: f64, slack: f64) -> bool {
    let Some(k) = err.iter().position(|&e| e < near) else {
        return false;
    };
    let mut best = err[k];
    for &e in &err[k..] {
        if e > best + slack {
            return false;
        }
        best = best.min(e);
    }
    true
}

/// The largest rise above the running minimum after first coming within `near`.
fn max_rise(err: &[f64], near: f64) -> f64 {
    let Some(k) = err.iter().position(|&e| e < near) else {
        return f64::INFINITY;
    };
    let mut best = err[k];
    let mut rise: f64 = 0.0;
    for &e in &err[k..] {
        rise = rise.max(e - best);
        best = best.min(e);
    }
    rise
}

const CASES: u64 = 100;
/// Pose goals: arm joints of the goal configuration within ±this of the start (rad).
const POSE_SPAN: f64 = 0.8;

#[test]
fn reaches_position_goals_within_1cm() {
    let mut f = fx();
    let mut fails = vec![];
    for seed in 0..CASES {
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
        let st = start(&mut f, &mut rng);
        let (p, _) = reachable_goal(&mut f, &st.q, &mut rng);
        let goal = Goal::pose(&f.model, &f.fabric.params, p, None);
        let t = run(&mut f, st, &goal, (p, None), &[], 8.0);
        let e = *t.pos_err.last().unwrap();
        if e >= 0.01 {
            fails.push((seed, e));
        }
    }
    assert!(
        fails.is_empty(),
        "{}/{CASES} missed: {fails:?}",
        fails.len()
    );
}

#[test]
fn reaches_pose_goals_within_1cm_and_2deg_without_oscillation() {
    let mut f = fx();
    let mut fails = vec![];
    for seed in 0..CASES {
        let mut rng = ChaCha8Rng::seed_from_u64(2000 + seed);
        let st = start(&mut f, &mut rng);
        let (p, r) = reachable_goal_within(&mut f, &st.q, Some(POSE_SPAN), &mut rng);
        let goal = Goal::pose(&f.model, &f.fabric.params, p, Some(&r));
        let t = run(&mut f, st, &goal, (p, Some(r)), &[], 10.0);
        let (e, a) = (*t.pos_err.last().unwrap(), *t.rot_err.last().unwrap());
        let calm = monotone_after(&t.rot_err, 5f64.to_radians(), 0.5f64.to_radians());
        if e >= 0.01 || a >= 2f64.to_radians() || !calm {
            fails.push((
                seed,
                e,
                a.to_degrees(),
                max_rise(&t.rot_err, 5f64.to_radians()).to_degrees(),
            ));
        }
    }
    assert!(
        fails.is_empty(),
        "{}/{CASES} missed: {fails:?}",
        fails.len()
    );
}

#[test]
fn comes_to_rest_at_the_goal_without_oscillation() {
    let mut f = fx();
    let mut fails = vec![];
    for seed in 0..CASES {
        let mut rng = ChaCha8Rng::seed_from_u64(3000 + seed);
        let st = start(&mut f, &mut rng);
        let (p, _) = reachable_goal(&mut f, &st.q, &mut rng);
        let goal = Goal::pose(&f.model, &f.fabric.params, p, None);
        let t = run(&mut f, st, &goal, (p, None), &[], 20.0);
        let e = *t.pos_err.last().unwrap();
        // After first coming within 2 cm the distance never grows by more than 2 mm.
        let calm = monotone_after(&t.pos_err, 0.02, 0.002);
        if e >= 0.01 || t.final_speed >= 1e-3 || !calm {
            fails.push((seed, e, t.final_speed, max_rise(&t.pos_err, 0.02)));
        }
    }
    assert!(
        fails.is_empty(),
        "{}/{CASES} failed: {fails:?}",
        fails.len()
    );
}

/// A table: a box from the floor to `top`, under the goal, shifted so it is at least
/// 5 cm clear of every robot sphere at the start.
fn table(f: &mut Fx, q0: &V9, goal: &Vector3<f64>, rng: &mut ChaCha8Rng) -> Option<Obstacle> {
    kinematics::forward(&f.model, &mut f.data.kin, q0, &V9::zeros());
    let spheres: Vec<(Vector3<f64>, f64)> = f
        .model
        .spheres()
        .iter()
        .map(|s| {
            let fr = f.data.kin.frame(s.frame);
            (fr.position + fr.rotation * s.center, s.radius)
        })
        .collect();
    for _ in 0..50 {
        let top = (goal.z - rng.random_range(0.1..0.3)).max(0.05);
        let half = Vector3::new(
            rng.random_range(0.2..0.5),
            rng.random_range(0.2..0.5),
            top / 2.0,
        );
        let c = Vector3::new(
            goal.x + rng.random_range(-0.2..0.2),
            goal.y + rng.random_range(-0.2..0.2),
            top / 2.0,
        );
        let shape = Shape::Box {
            center: c,
            rotation: *nalgebra::Rotation3::from_axis_angle(
                &Vector3::z_axis(),
                rng.random_range(-1.0..1.0),
            )
            .matrix(),
            half_extents: half,
        };
        let clear = spheres.iter().all(|(p, r)| {
            let d = shape.distance(p);
            d.core - d.core_radius - r >= 0.05
        });
        if clear {
            return Some(Obstacle::fixed(shape));
        }
    }
    None
}

#[test]
fn never_penetrates_10_spheres_and_a_table() {
    let mut f = fx();
    let mut fails = vec![];
    let mut cases = 0;
    let mut seed = 0;
    while cases < CASES {
        seed += 1;
        let mut rng = ChaCha8Rng::seed_from_u64(4000 + seed);
        let st = start(&mut f, &mut rng);
        // The golden recipe: goal at ρ ∈ [0.5, 1.5], z ∈ [0.3, 0.9]; 10 spheres near the
        // straight tool-to-goal path, 5 cm clear of the robot at the start.
        let gp = scenario::random_goal(&st.q, &mut rng);
        let mut obs = scenario::obstacles_near_path(
            &f.model,
            &mut f.data.kin,
            &st.q,
            &gp,
            10,
            0.05,
            &mut rng,
        );
        let Some(t) = table(&mut f, &st.q, &gp, &mut rng) else {
            continue;
        };
        if obs.len() < 10 {
            continue;
        }
        obs.push(t);
        cases += 1;
        let goal = Goal::pose(&f.model, &f.fabric.params, gp, None);
        let tr = run(&mut f, st, &goal, (gp, None), &obs, 8.0);
        if tr.min_clearance < 0.0 {
            fails.push((seed, tr.min_clearance));
        }
    }
    assert!(
        fails.is_empty(),
        "{}/{CASES} penetrated: {fails:?}",
        fails.len()
    );
}

#[test]
fn never_leaves_joint_limits() {
    // Starts near a limit moving toward it at up to the velocity limit, goals anywhere:
    // through the command stage no joint may leave its range.
    let mut f = fx();
    let mut fails = vec![];
    for seed in 0..CASES {
        let mut rng = ChaCha8Rng::seed_from_u64(5000 + seed);
        let mut st = start(&mut f, &mut rng);
        for i in 3..9 {
            let (lo, hi) = (f.model.lower()[i], f.model.upper()[i]);
            if !(lo.is_finite() && hi.is_finite()) {
                continue;
            }
            let up = rng.random_bool(0.5);
            let frac = rng.random_range(0.9..0.99);
            st.q[i] = if up { hi * frac } else { lo * frac };
            let v = f.model.velocity_limit()[i] * rng.random_range(0.3..1.0);
            st.qd[i] = if up { v } else { -v };
        }
        let gp = scenario::random_goal(&st.q, &mut rng);
        let goal = Goal::pose(&f.model, &f.fabric.params, gp, None);
        let t = run(&mut f, st, &goal, (gp, None), &[], 3.0);
        if !t.in_limits {
            fails.push(seed);
        }
    }
    assert!(
        fails.is_empty(),
        "{}/{CASES} left limits: {fails:?}",
        fails.len()
    );
}

#[test]
fn identical_inputs_give_bit_identical_outputs() {
    let mut f = fx();
    let mut g = fx();
    for seed in 0..CASES {
        let mut rng = ChaCha8Rng::seed_from_u64(6000 + seed);
        let st0 = start(&mut f, &mut rng);
        let gp = scenario::random_goal(&st0.q, &mut rng);
        let obs = scenario::obstacles_near_path(
            &f.model,
            &mut f.data.kin,
            &st0.q,
            &gp,
            10,
            0.05,
            &mut rng,
        );
        let goal = Goal::pose(&f.model, &f.fabric.params, gp, None);
        // `f` is reused across cases (dirty workspace), `g` gets a fresh one per case.
        g.data = FabricData::new(&g.model);
        let (mut a, mut b) = (st0, st0);
        for k in 0..100 {
            let ca = f
                .fabric
                .step(&f.model, &mut f.data, &a, &goal, &obs, DT)
                .unwrap();
            let cb = g
                .fabric
                .step(&g.model, &mut g.data, &b, &goal, &obs, DT)
                .unwrap();
            for i in 0..9 {
                assert_eq!(
                    ca.qdd[i].to_bits(),
                    cb.qdd[i].to_bits(),
                    "seed {seed} step {k}"
                );
                assert_eq!(ca.velocity[i].to_bits(), cb.velocity[i].to_bits());
            }
            scenario::integrate(&mut a, &ca, DT);
            scenario::integrate(&mut b, &cb, DT);
        }
    }
}
