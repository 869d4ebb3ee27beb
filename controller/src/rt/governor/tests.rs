//! Tests of the governor: closed loops against simulated drives, and its history integral.

use super::*;
use crate::fabrics::{Obstacle, Shape};
use nalgebra::Matrix3;

fn model() -> Model<N> {
    let p = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/robot.toml");
    Model::load(std::path::Path::new(p)).expect("deploy model")
}

/// The simulated drives of [`closed_loop`].
#[derive(Clone, Copy)]
struct Drive {
    /// Their acceleration limits, as a multiple of the model's.
    factor: f64,
    /// How long the motion trails their reference (s, a pure delay).
    lag_s: f64,
}

const AS_MODELLED: Drive = Drive {
    factor: 1.0,
    lag_s: 0.0,
};

/// Closed loop for 6 s: every 40 ms the governor (its `lag_s` given, or none: the
/// command goes out unscaled) scales the wanted command `want`; in between, every
/// DoF's drive ramps its reference toward the scaled command at the model's limits
/// times `drive.factor` (1 ms steps; the base's reference in its body frame) and the
/// robot moves as that reference was `drive.lag_s` before. Returns the smallest
/// clearance between any sphere and `obstacle` along the way.
fn closed_loop(want: V, obstacle: Shape, drive: Drive, governor: Option<f64>) -> f64 {
    let run = run_loop(want, obstacle, drive, governor, Touchable::NONE);
    run.hand.min(run.body)
}

/// What one closed loop saw.
struct Run {
    /// Smallest clearance of the hand's spheres to the obstacle (m).
    hand: f64,
    /// ... of every other sphere.
    body: f64,
    /// The configuration at every 40 ms tick.
    q: Vec<V>,
}

/// [`closed_loop`] with the obstacle (index 0) in `touch` or not; both clearances.
fn run_loop(
    want: V,
    obstacle: Shape,
    drive: Drive,
    governor: Option<f64>,
    touch: Touchable,
) -> Run {
    let secs = 6.0;
    let m = model();
    let cfg = GovernorConfig {
        period_s: 0.04,
        lag_s: governor.unwrap_or(0.0),
        margin_m: 0.01,
    };
    let mut g = Governor::new(&m, cfg);
    let mut obs = Obstacles::new();
    obs.push(Obstacle::fixed(obstacle)).expect("capacity");
    let mut kin = Data::new(&m);
    let mut q = V::zeros();
    q[4] = -0.28;
    q[5] = 1.3;
    let (mut r, mut sent) = (V::zeros(), V::zeros());
    // The reference of the last `lag_s` (1 ms steps), oldest first: what moves the robot.
    let delay = (drive.lag_s * 1000.0).round() as usize;
    let mut trail = std::collections::VecDeque::from(vec![V::zeros(); delay + 1]);
    let (mut hand, mut body) = (f64::INFINITY, f64::INFINITY);
    let mut path = Vec::new();
    let accel = m.acceleration_limit() * drive.factor;
    kinematics::forward(&m, &mut kin, &q, &V::zeros());
    kinematics::spheres(&m, &mut kin);
    let ee = kin.frame_position(m.ee_frame());
    let start = m
        .spheres()
        .iter()
        .enumerate()
        .map(|(i, sp)| {
            let d = obstacle.distance(&kin.spheres[i].p);
            d.core - d.core_radius - sp.radius
        })
        .fold(f64::INFINITY, f64::min);
    eprintln!("start: tool at {:?}, clearance {start:.3} m", ee.as_slice());
    for _ in 0..(secs / 0.04) as usize {
        let moving = from_drive(&trail[0], q[2]);
        let state = State { q, qd: moving };
        path.push(q);
        let s = g.scale(&m, &obs, touch, &state, &sent, &want);
        sent = want * if governor.is_some() { s } else { 1.0 };
        // The base driver turns the command into its body frame once per write and
        // ramps its body-frame reference toward it (which turns with the chassis).
        let cd = to_drive(&g.clamp(&sent), q[2]);
        for _ in 0..40 {
            r = V::from_fn(|j, _| ramp(r[j], cd[j], accel[j], 0.001).1);
            trail.push_back(r);
            trail.pop_front();
            q += from_drive(&trail[0], q[2]) * 0.001;
            kinematics::forward(&m, &mut kin, &q, &V::zeros());
            kinematics::spheres(&m, &mut kin);
            for (i, sp) in m.spheres().iter().enumerate() {
                let d = obstacle.distance(&kin.spheres[i].p);
                let c = d.core - d.core_radius - sp.radius;
                let min = if m.is_hand_sphere(i) {
                    &mut hand
                } else {
                    &mut body
                };
                *min = min.min(c);
            }
        }
    }
    Run {
        hand,
        body,
        q: path,
    }
}

/// The three motions of issue #14: the base driving at full speed at a sphere at
/// chassis height; the base driving past one while turning (the chassis' corners
/// sweep); the arm's shoulder and elbow swinging the gripper down into a table top at
/// full joint speed (their drives ramp at 0.43 and 0.34 rad/s²).
fn cases() -> [(&'static str, V, Shape); 3] {
    let mut at = V::zeros();
    at[0] = 1.3;
    let mut past = V::zeros();
    past[0] = 1.0;
    past[2] = 1.5;
    let mut arm = V::zeros();
    arm[4] = 1.6;
    arm[5] = -1.6;
    let ball = |x: f64, y: f64| Shape::Sphere {
        center: Vector3::new(x, y, 0.3),
        radius: 0.22,
    };
    let table = Shape::Box {
        center: Vector3::new(0.85, 0.0, 0.175),
        rotation: Matrix3::identity(),
        half_extents: Vector3::new(0.3, 0.4, 0.175),
    };
    [
        ("at a ball", at, ball(1.6, 0.0)),
        ("past a ball, turning", past, ball(1.2, 0.5)),
        ("arm into a table", arm, table),
    ]
}

#[test]
fn knowing_the_drives_ramps_the_robot_stops_clear() {
    for (name, want, obstacle) in cases() {
        let c = closed_loop(want, obstacle, AS_MODELLED, Some(0.0));
        eprintln!("{name}: min clearance {c:.4} m");
        assert!(c > 0.0, "{name}: clearance {c:.4} m");
    }
}

/// The lag is only known to lie in [0, `lag_s`]: drives trailing their reference by
/// any lag in it (here every 40 ms of it) stop clear, the chassis turning included.
#[test]
fn a_drive_lagging_anywhere_in_the_assumed_interval_stops_clear() {
    for (name, want, obstacle) in cases() {
        for k in 0..=5 {
            let drive = Drive {
                factor: 1.0,
                lag_s: 0.04 * k as f64,
            };
            let c = closed_loop(want, obstacle, drive, Some(0.2));
            eprintln!(
                "{name}, drive lag {:.2} s: min clearance {c:.4} m",
                drive.lag_s
            );
            assert!(
                c > 0.0,
                "{name}, lag {:.2} s: clearance {c:.4} m",
                drive.lag_s
            );
        }
    }
}

/// The negative cases: ungoverned, every motion ends in contact; a governor that
/// believes the drives ramp three times faster than they do (as the old one did for
/// the arm: 0.7 m/s² per sphere) lets the base hit the ball; so does one that assumes
/// no lag when the drives trail by 0.2 s.
#[test]
fn ungoverned_or_assuming_faster_drives_ends_in_contact() {
    for (name, want, obstacle) in cases() {
        let c = closed_loop(want, obstacle, AS_MODELLED, None);
        eprintln!("{name}, ungoverned: min clearance {c:.4} m");
        assert!(
            c < 0.0,
            "{name}: clear ungoverned ({c:.4} m): the case tests nothing"
        );
    }
    let (name, want, obstacle) = cases()[0];
    let slow = Drive {
        factor: 1.0 / 3.0,
        lag_s: 0.0,
    };
    let c = closed_loop(want, obstacle, slow, Some(0.0));
    eprintln!("{name}, drives 3x slower than assumed: min clearance {c:.4} m");
    assert!(
        c < 0.0,
        "{name}: still clear ({c:.4} m): the ramps do not matter here"
    );
    let late = Drive {
        factor: 1.0,
        lag_s: 0.2,
    };
    let c = closed_loop(want, obstacle, late, Some(0.0));
    eprintln!("{name}, drives 0.2 s late, none assumed: min clearance {c:.4} m");
    assert!(
        c < 0.0,
        "{name}: still clear ({c:.4} m): the lag does not matter here"
    );
}

/// The touch (`fabrics/touch.rs`): the arm swings the gripper down (the third case) at a
/// small ball lying on the ungoverned path of a sphere of the hand — or of the wrist's,
/// the last link before the hand — where nothing is at the start. The governor keeps the
/// hand off the ball unless the ball is touchable; then the hand reaches it. A touchable
/// ball on the wrist's path still stops the wrist clear: the touch exempts the hand's
/// pairs only.
#[test]
fn the_hand_may_reach_what_it_may_touch_and_no_other_link_does() {
    let m = model();
    let (_, want, _) = cases()[2];
    let nowhere = Shape::Sphere {
        center: Vector3::new(9.0, 9.0, 9.0),
        radius: 0.03,
    };
    let free = run_loop(want, nowhere, AS_MODELLED, None, Touchable::NONE);
    let n = m.spheres().len();
    let hand_i = (0..n).rev().find(|&i| m.is_hand_sphere(i)).expect("a hand");
    let wrist_i = (0..n)
        .rev()
        .find(|&i| !m.is_hand_sphere(i))
        .expect("a wrist");
    let centres = |q: &V| {
        let mut kin = Data::new(&m);
        kinematics::forward(&m, &mut kin, q, &V::zeros());
        kinematics::spheres(&m, &mut kin);
        (0..n).map(|i| kin.spheres[i].p).collect::<Vec<_>>()
    };
    let start = centres(&free.q[0]);
    // A ball on sphere `i`'s ungoverned path, the first (from 0.4 s on) clear of every
    // sphere at the start by 5 cm: the contact, if any, is the robot's doing.
    let ball = |i: usize| {
        (10..free.q.len())
            .map(|k| centres(&free.q[k])[i])
            .find(|c| {
                m.spheres()
                    .iter()
                    .zip(&start)
                    .all(|(sp, p)| (c - p).norm() - sp.radius - 0.03 > 0.05)
            })
            .map(|center| Shape::Sphere {
                center,
                radius: 0.03,
            })
            .expect("a point on the path clear of the start")
    };
    let mut it = Touchable::NONE;
    it.insert(0);
    let gov = Some(0.0);
    // The hand's ball: kept off, unless touchable.
    let kept = run_loop(want, ball(hand_i), AS_MODELLED, gov, Touchable::NONE);
    let reached = run_loop(want, ball(hand_i), AS_MODELLED, gov, it);
    eprintln!(
        "hand's ball: {:.4} m not touchable, {:.4} m touchable",
        kept.hand, reached.hand
    );
    assert!(
        kept.hand > 0.0 && kept.body > 0.0,
        "kept off: {:.4}",
        kept.hand
    );
    assert!(
        reached.hand < 0.0,
        "touchable: the hand reaches it ({:.4})",
        reached.hand
    );
    assert!(reached.body > 0.0, "and only the hand: {:.4}", reached.body);
    // The wrist's ball, touchable: the wrist still stops clear; ungoverned it would not.
    let wrist = run_loop(want, ball(wrist_i), AS_MODELLED, gov, it);
    let loose = run_loop(want, ball(wrist_i), AS_MODELLED, None, it);
    eprintln!(
        "wrist's ball, touchable: {:.4} m governed, {:.4} m ungoverned",
        wrist.body, loose.body
    );
    assert!(wrist.body > 0.0, "the wrist is stopped: {:.4}", wrist.body);
    assert!(
        loose.body < 0.0,
        "the case tests nothing: {:.4}",
        loose.body
    );
}

/// The reference history's integral against a direct sum: a reference ramping from
/// 0 to 1 over 10 periods and then holding, integrated from 0.13 s back to now, on a
/// 1000 times finer grid.
#[test]
fn the_history_integral_matches_a_fine_sum() {
    let m = model();
    let cfg = GovernorConfig {
        period_s: 0.04,
        lag_s: 0.2,
        margin_m: 0.01,
    };
    let mut g = Governor::new(&m, cfg);
    let zero = V::zeros();
    let mut cmd = V::zeros();
    cmd[3] = 1.0;
    // joint_1 ramps at 0.86 rad/s²: 0.0344 per period, 1 reached after 29 periods.
    for _ in 0..40 {
        g.sent(&zero, &zero, &cmd);
    }
    cmd[3] = 0.0;
    for _ in 0..3 {
        g.sent(&zero, &zero, &cmd);
    }
    let r = *g.reference().expect("modelled");
    g.integrate_history(&r);
    // The same reference, from its definition: ramping down from 1 at 0.86 for the
    // last 3 periods (0.12 s), before that at 1.
    let refv = |ago: f64| {
        if ago < 0.12 {
            1.0 - 0.86 * (0.12 - ago)
        } else {
            1.0
        }
    };
    let n = 130_000;
    let h = 0.13 / n as f64;
    let direct: f64 = (0..n).map(|i| refv((i as f64 + 0.5) * h) * h).sum();
    let got = g.since(3, -0.13);
    assert!((got - direct).abs() < 1e-9, "{got} vs {direct}");
}
