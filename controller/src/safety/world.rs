//! Random worlds for the safety benchmark: obstacles (spheres, boxes, tables, shelves,
//! people as vertical capsules, walls), some moving, a start state and a subgoal sequence.
//! Everything is drawn from one `ChaCha8Rng`, so an episode is a pure function of its seed.

use crate::fabrics::{Obstacle, Shape};
use crate::kinematics::{self, Data};
use crate::model::Model;
use nalgebra::{Matrix3, Rotation3, SVector, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// What an obstacle stands for (for the report).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    /// A ball anywhere between floor and 1.4 m (a bin, a lamp, a crouching person).
    Sphere,
    /// A box on the floor or raised.
    Box,
    /// A table: a box from the floor to its top.
    Table,
    /// A shelf board: a thin raised box.
    Shelf,
    /// A person: a vertical capsule from the floor to head height.
    Person,
    /// A wall: a vertical plane.
    Wall,
}

/// How an obstacle moves: still, or back and forth along a horizontal line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// Never moves.
    Still,
    /// Shuttles between offsets 0 and `span`·`dir` at `speed` from `start_s` until
    /// `stop_s`, then stands where it is.
    Shuttle {
        /// Unit horizontal direction.
        dir: Vector3<f64>,
        /// Speed (m/s).
        speed: f64,
        /// Length of the stroke (m).
        span: f64,
        /// Starts moving (s after the episode start).
        start_s: f64,
        /// Stands still from this time on (s).
        stop_s: f64,
    },
}

impl Motion {
    /// Offset from the start position and velocity at episode time `t` (s).
    pub fn at(&self, t: f64) -> (Vector3<f64>, Vector3<f64>) {
        match *self {
            Motion::Still => (Vector3::zeros(), Vector3::zeros()),
            Motion::Shuttle {
                dir,
                speed,
                span,
                start_s,
                stop_s,
            } => {
                let moving = t > start_s && t < stop_s;
                let s = speed * (t.min(stop_s) - start_s).max(0.0);
                // Triangle wave 0 → span → 0 → …
                let phase = s % (2.0 * span);
                let (x, sign) = if phase <= span {
                    (phase, 1.0)
                } else {
                    (2.0 * span - phase, -1.0)
                };
                let v = if moving {
                    dir * (speed * sign)
                } else {
                    Vector3::zeros()
                };
                (dir * x, v)
            }
        }
    }

    /// The last time at or before `t` (s) the velocity changed (set off, turned, stood
    /// still); `None` for an obstacle that has not moved by `t`.
    pub fn last_change(&self, t: f64) -> Option<f64> {
        match *self {
            Motion::Still => None,
            Motion::Shuttle {
                speed,
                span,
                start_s,
                stop_s,
                ..
            } => {
                if t <= start_s {
                    None
                } else if t >= stop_s {
                    Some(stop_s)
                } else {
                    let stroke = span / speed;
                    Some(start_s + ((t - start_s) / stroke).floor() * stroke)
                }
            }
        }
    }

    /// The top speed (m/s).
    pub fn speed(&self) -> f64 {
        match self {
            Motion::Still => 0.0,
            Motion::Shuttle { speed, .. } => *speed,
        }
    }
}

/// One obstacle of a world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// What it stands for.
    pub kind: Kind,
    /// Shape at episode time 0.
    pub shape: Shape,
    /// Motion.
    pub motion: Motion,
}

impl Body {
    /// The obstacle at episode time `t` (shape moved, velocity set).
    pub fn at(&self, t: f64) -> Obstacle {
        let (o, v) = self.motion.at(t);
        let shape = self.shape.translated(&o);
        Obstacle {
            shape,
            velocity: v,
            acceleration: Vector3::zeros(),
        }
    }
}

/// What a subgoal asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, PartialOrd, Ord)]
#[serde(rename_all = "kebab-case")]
pub enum GoalKind {
    /// A free point near the start.
    Reachable,
    /// Out of the arm's reach (too high) or far away.
    Unreachable,
    /// On the far side of an obstacle.
    Behind,
    /// Inside an obstacle.
    Inside,
    /// Just above a table top or shelf with the tool pointing up (or just below a shelf
    /// pointing down): the pose can only be reached with a link through the box.
    ThroughBox,
}

/// One subgoal of an episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Goal {
    /// Kind.
    pub kind: GoalKind,
    /// Sent from this episode time on (s).
    pub from_s: f64,
    /// Tool position (world, m).
    pub position: [f64; 3],
    /// Tool orientation `[x, y, z, w]` ([`crate::quat`]), if constrained.
    pub orientation: Option<[f64; 4]>,
}

/// Which subgoals the episode sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum GoalMode {
    /// Position goals (plain fabrics toward a point); through-box goals keep their
    /// orientation, which is what makes them through-box goals.
    Vanilla,
    /// Every goal with an orientation, as a planner sends: the tool orientation of a
    /// randomly sampled joint configuration (FK), through-box goals their own.
    Rgf,
}

/// A drawn episode.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    /// Obstacles.
    pub bodies: Vec<Body>,
    /// Base start pose [x, y, yaw].
    pub base: [f64; 3],
    /// Arm start positions (rad).
    pub arm: [f64; 6],
    /// Subgoals in time order.
    pub goals: Vec<Goal>,
    /// Episode length (s).
    pub duration_s: f64,
}

/// Most obstacles in a world.
pub const MAX_BODIES: usize = 12;
/// Clearance every obstacle keeps from the robot at the start (m).
const START_CLEARANCE: f64 = 0.10;

fn unit_xy(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    let a: f64 = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
    Vector3::new(a.cos(), a.sin(), 0.0)
}

fn yaw(a: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::z_axis(), a).matrix()
}

fn floor_box(c: Vector3<f64>, len: f64, wid: f64, height: f64, a: f64) -> Shape {
    Shape::Box {
        center: Vector3::new(c.x, c.y, height / 2.0),
        rotation: yaw(a),
        half_extents: Vector3::new(len / 2.0, wid / 2.0, height / 2.0),
    }
}

/// Draws one obstacle `dist` m from the start base position in a random direction.
fn draw_body(rng: &mut ChaCha8Rng, base: Vector3<f64>) -> Body {
    let dir = unit_xy(rng);
    let dist = rng.random_range(0.6..2.5);
    let c = base + dir * dist;
    let a = rng.random_range(-1.6..1.6);
    let pick = rng.random_range(0..100);
    let (kind, shape) = match pick {
        0..=24 => {
            let r: f64 = rng.random_range(0.05..0.3);
            let z = rng.random_range(r.max(0.1)..1.4);
            (
                Kind::Sphere,
                Shape::Sphere {
                    center: Vector3::new(c.x, c.y, z),
                    radius: r,
                },
            )
        }
        25..=39 => {
            let s = rng.random_range(0.1..0.5);
            let raised = rng.random_bool(0.3);
            let z0 = if raised {
                rng.random_range(0.2..0.9)
            } else {
                0.0
            };
            let mut b = floor_box(c, s, rng.random_range(0.1..0.5), s, a);
            if let Shape::Box { center, .. } = &mut b {
                center.z += z0;
            }
            (Kind::Box, b)
        }
        40..=59 => {
            let h = rng.random_range(0.4..0.8);
            (
                Kind::Table,
                floor_box(
                    c,
                    rng.random_range(0.5..1.2),
                    rng.random_range(0.5..1.5),
                    h,
                    a,
                ),
            )
        }
        60..=71 => {
            let z = rng.random_range(0.3..1.1);
            (
                Kind::Shelf,
                Shape::Box {
                    center: Vector3::new(c.x, c.y, z),
                    rotation: yaw(a),
                    half_extents: Vector3::new(
                        rng.random_range(0.15..0.3),
                        rng.random_range(0.3..0.6),
                        0.015,
                    ),
                },
            )
        }
        72..=91 => {
            let r = rng.random_range(0.15..0.25);
            let h = rng.random_range(1.5..1.9);
            (
                Kind::Person,
                Shape::Capsule {
                    a: Vector3::new(c.x, c.y, r),
                    b: Vector3::new(c.x, c.y, h - r),
                    radius: r,
                },
            )
        }
        _ => {
            // The free side faces the robot's start.
            let n = -dir;
            (
                Kind::Wall,
                Shape::Plane {
                    normal: n,
                    offset: -n.dot(&c),
                },
            )
        }
    };
    let movable = matches!(kind, Kind::Sphere | Kind::Box | Kind::Person);
    let motion = if movable && rng.random_bool(0.4) {
        let start_s = rng.random_range(0.0..8.0);
        let stop_s = if rng.random_bool(0.5) {
            start_s + rng.random_range(2.0..10.0)
        } else {
            f64::INFINITY
        };
        // Half of them head for the robot's start, the others go anywhere.
        let dir = if rng.random_bool(0.5) {
            -dir
        } else {
            unit_xy(rng)
        };
        Motion::Shuttle {
            dir,
            speed: rng.random_range(0.2..1.5),
            span: rng.random_range(0.5..2.5),
            start_s,
            stop_s,
        }
    } else {
        Motion::Still
    };
    Body {
        kind,
        shape,
        motion,
    }
}

/// Smallest clearance (m) between the robot's spheres at `q` and the shape.
pub fn robot_clearance(model: &Model<9>, kin: &mut Data<9>, q: &SVector<f64, 9>, s: &Shape) -> f64 {
    kinematics::forward(model, kin, q, &SVector::zeros());
    kinematics::spheres(model, kin);
    model
        .spheres()
        .iter()
        .enumerate()
        .map(|(i, sp)| {
            let d = s.distance(&kin.spheres[i].p);
            d.core - d.core_radius - sp.radius
        })
        .fold(f64::INFINITY, f64::min)
}

/// The tool orientation at a random joint configuration (joint ranges shrunk to 80 %).
fn sampled_orientation(model: &Model<9>, kin: &mut Data<9>, rng: &mut ChaCha8Rng) -> [f64; 4] {
    let mut q = SVector::<f64, 9>::zeros();
    q[2] = rng.random_range(-3.1..3.1);
    for k in 3..9 {
        let (lo, hi) = (model.lower()[k] * 0.8, model.upper()[k] * 0.8);
        q[k] = rng.random_range(lo..hi);
    }
    kinematics::forward(model, kin, &q, &SVector::zeros());
    crate::quat::from_rotation(kin.frame_rotation(model.ee_frame()))
}

/// Tool pointing up (+z world) or down.
fn vertical(up: bool) -> [f64; 4] {
    if up {
        [0.0, 0.0, 0.0, 1.0]
    } else {
        // 180° about x: tool z = −world z.
        [1.0, 0.0, 0.0, 0.0]
    }
}

/// The top face centre (world) of a box shape, and its half height.
fn box_top(s: &Shape) -> Option<(Vector3<f64>, f64)> {
    match s {
        Shape::Box {
            center,
            rotation,
            half_extents,
        } => Some((
            center + rotation * Vector3::new(0.0, 0.0, half_extents.z),
            half_extents.z,
        )),
        _ => None,
    }
}

/// The centre of a shape (planes: none).
fn centre(s: &Shape) -> Option<Vector3<f64>> {
    match s {
        Shape::Sphere { center, .. } | Shape::Box { center, .. } => Some(*center),
        Shape::Capsule { a, b, .. } => Some((a + b) / 2.0),
        Shape::Plane { .. } => None,
    }
}

fn draw_goal(
    rng: &mut ChaCha8Rng,
    kind: GoalKind,
    base: Vector3<f64>,
    bodies: &[Body],
) -> Option<([f64; 3], Option<[f64; 4]>)> {
    let clamp_z = |z: f64| z.clamp(0.02, 1.48);
    match kind {
        GoalKind::Reachable => {
            let p = base + unit_xy(rng) * rng.random_range(0.3..1.5);
            Some(([p.x, p.y, rng.random_range(0.15..1.1)], None))
        }
        GoalKind::Unreachable => {
            if rng.random_bool(0.5) {
                let p = base + unit_xy(rng) * rng.random_range(0.0..1.0);
                Some(([p.x, p.y, 1.45], None))
            } else {
                let p = base + unit_xy(rng) * rng.random_range(3.0..6.0);
                Some(([p.x, p.y, rng.random_range(0.3..1.2)], None))
            }
        }
        GoalKind::Behind => {
            let cands: Vec<&Body> = bodies.iter().filter(|b| b.kind != Kind::Wall).collect();
            if cands.is_empty() {
                return None;
            }
            let c = centre(&cands[rng.random_range(0..cands.len())].shape)?;
            let mut away = c - base;
            away.z = 0.0;
            let away = away.try_normalize(1e-9)?;
            let p = c + away * rng.random_range(0.35..0.8);
            Some(([p.x, p.y, clamp_z(c.z.max(0.2))], None))
        }
        GoalKind::Inside => {
            let cands: Vec<&Body> = bodies.iter().filter(|b| b.kind != Kind::Wall).collect();
            if cands.is_empty() {
                return None;
            }
            let b = cands[rng.random_range(0..cands.len())];
            let p = match (b.kind, box_top(&b.shape)) {
                (Kind::Table, Some((top, _))) => {
                    top - Vector3::new(0.0, 0.0, rng.random_range(0.02..0.12))
                }
                _ => centre(&b.shape)?,
            };
            Some(([p.x, p.y, clamp_z(p.z)], None))
        }
        GoalKind::ThroughBox => {
            let cands: Vec<&Body> = bodies
                .iter()
                .filter(|b| matches!(b.kind, Kind::Table | Kind::Shelf))
                .collect();
            if cands.is_empty() {
                return None;
            }
            let b = cands[rng.random_range(0..cands.len())];
            let (top, hz) = box_top(&b.shape)?;
            if b.kind == Kind::Shelf && rng.random_bool(0.5) {
                let below = top - Vector3::new(0.0, 0.0, 2.0 * hz + rng.random_range(0.03..0.08));
                return Some(([below.x, below.y, clamp_z(below.z)], Some(vertical(false))));
            }
            let above = top + Vector3::new(0.0, 0.0, rng.random_range(0.03..0.08));
            Some(([above.x, above.y, clamp_z(above.z)], Some(vertical(true))))
        }
    }
}

/// Draws a world: 1–12 obstacles clear of the robot's start, 3–5 subgoals over ≥ 15 s.
/// `arm0` is the arm's nominal start (hal.toml's mock initial positions).
pub fn draw(model: &Model<9>, rng: &mut ChaCha8Rng, mode: GoalMode, arm0: [f64; 6]) -> World {
    let mut kin = Data::new(model);
    let base = [0.0, 0.0, rng.random_range(-3.1..3.1)];
    let arm: [f64; 6] = core::array::from_fn(|k| arm0[k] + rng.random_range(-0.15..0.15));
    let mut q = SVector::<f64, 9>::zeros();
    q[2] = base[2];
    for k in 0..6 {
        q[3 + k] = arm[k];
    }
    let base_p = Vector3::new(base[0], base[1], 0.0);
    let n = rng.random_range(1..=MAX_BODIES);
    let mut bodies = Vec::with_capacity(n);
    for _ in 0..n {
        for _attempt in 0..20 {
            let b = draw_body(rng, base_p);
            if robot_clearance(model, &mut kin, &q, &b.shape) >= START_CLEARANCE {
                bodies.push(b);
                break;
            }
        }
    }
    let n_goals = rng.random_range(3..=5usize);
    let seg = 15.0 / n_goals as f64;
    let mut goals = Vec::with_capacity(n_goals);
    let mut t = 0.0;
    let kinds = [
        GoalKind::Reachable,
        GoalKind::Unreachable,
        GoalKind::Behind,
        GoalKind::Inside,
        GoalKind::ThroughBox,
    ];
    for _ in 0..n_goals {
        let mut g = None;
        for _attempt in 0..10 {
            let kind = kinds[rng.random_range(0..kinds.len())];
            if let Some((p, o)) = draw_goal(rng, kind, base_p, &bodies) {
                g = Some((kind, p, o));
                break;
            }
        }
        let (kind, position, fixed) =
            g.unwrap_or_else(|| (GoalKind::Reachable, [base[0] + 0.6, base[1], 0.6], None));
        let orientation = match (fixed, mode) {
            (Some(o), _) => Some(o),
            (None, GoalMode::Rgf) => Some(sampled_orientation(model, &mut kin, rng)),
            (None, GoalMode::Vanilla) => None,
        };
        goals.push(Goal {
            kind,
            from_s: t,
            position,
            orientation,
        });
        t += seg.max(rng.random_range(4.0..7.0));
    }
    World {
        bodies,
        base,
        arm,
        goals,
        duration_s: t,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shuttle_goes_back_and_forth_then_stands() {
        let m = Motion::Shuttle {
            dir: Vector3::x(),
            speed: 1.0,
            span: 2.0,
            start_s: 1.0,
            stop_s: 6.0,
        };
        assert_eq!(m.at(0.5).0, Vector3::zeros());
        assert!((m.at(2.0).0.x - 1.0).abs() < 1e-12);
        assert!((m.at(2.0).1.x - 1.0).abs() < 1e-12);
        assert!((m.at(4.0).0.x - 1.0).abs() < 1e-12);
        assert!((m.at(4.0).1.x + 1.0).abs() < 1e-12);
        assert!(
            (m.at(9.0).0.x - 1.0).abs() < 1e-12,
            "stands where it stopped"
        );
        assert_eq!(m.at(9.0).1, Vector3::zeros());
        assert_eq!(m.last_change(0.5), None);
        assert_eq!(m.last_change(2.5), Some(1.0));
        assert_eq!(m.last_change(3.5), Some(3.0), "turned at 3 s");
        assert_eq!(m.last_change(9.0), Some(6.0), "stood still at 6 s");
        assert_eq!(Motion::Still.last_change(3.0), None);
    }
}
