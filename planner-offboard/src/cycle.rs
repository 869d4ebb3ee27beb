//! One planner cycle, the same for the ROS 2 node and the simulator: the inputs a robot's
//! planner receives (perception's obstacles, the peers' proxy spheres, the grasp candidate)
//! are taken in here, aged here, selected here, and solved by the [`RecedingPlanner`].
//!
//! ```text
//! rgf_msgs/ObstacleArray ──convert::obstacle──▶ intake::spheres_of ─┐  (protective radius
//! /<peer>/collision_spheres (proxies) ──────────────────────────────┤   for moving ones)
//!                                          age ≤ cycle.obstacle_timeout_s
//!                                          nearest nlp.max_obstacles to any collision link
//!                                                                   ▼
//! state q, GraspCandidate (its own interval) ─────────▶ RecedingPlanner::update ─▶ Ok(subgoal)
//!                                                                     └─▶ Err: send nothing
//! ```
//!
//! **Peer model.** A peer is the coarse proxy set it publishes ([`rgf_controller::proxies`]):
//! the bounding spheres of its links, the same spheres its neighbours' fabrics avoid. One
//! model for planner and controller, tight enough for robots side by side, and every model
//! sphere of the peer inside it. Peers are not given the speed-and-separation radius: they
//! are robots that see us and brake for us; people (perception's moving obstacles) are.
//!
//! **Selection.** The NLP takes at most `nlp.max_obstacles` spheres; the ones kept are the
//! nearest (surface to surface) to any of the planner's collision links at the current state
//! — the wrist near a table top counts as much as the chassis — ties in input order.
//!
//! **The object it grasps is not in its way.** Perception reports the objects lying on the
//! tables like any obstacle; the planner drops the ones the candidate's touch exempts
//! ([`Touch::exempts`]: static spheres no larger than `cycle.touch_radius_m`, centred
//! within it of the candidate) so that its plan may end at the grasp point. Its subgoal
//! carries the same kind of touch for the controller ([`subgoal_msg`]), which lets only
//! the hand reach them; everything else keeps its distance.
//!
//! **No plan, no subgoal — for a while.** An `Err` means nothing is sent this cycle; the
//! controller's subgoal expires and it holds. With `[recovery]` configured,
//! [`PlannerCycle::step`] ends a long run of failed cycles with a recovery subgoal (the
//! candidate for the fabric alone, or backing off for a peer that outranks this robot:
//! [`crate::recovery`]).
//!
//! Why over 600 lines: its unit tests (from line 567); the cycle itself is about 560 lines.

use crate::config::NodeConfig;
use crate::controller_kin::ControllerKin;
use crate::intake::{self, Intake};
use crate::kin::{Config, Jac3, Kinematics, JOINTS, NQ};
use crate::problem::AxisName;
use crate::problem::Obstacle as Sphere;
use crate::receding::{Approach, CurrentConfig, GraspCandidate, Plan, PlanError, RecedingPlanner};
use crate::recovery::{Behaviour, Recovery, Seen};
use crate::task::Task;
use nalgebra::{Matrix3, Vector3};
use rgf_controller::fabrics::Touch;
use rgf_controller::ros::convert;
use rgf_ros::msgs::builtin;
use rgf_ros::msgs::geometry_msgs::{Point, Pose, PoseStamped, Quaternion};
use rgf_ros::msgs::rgf::{
    CollisionSpheres, GraspCandidate as CandidateMsg, ObstacleArray, Subgoal as SubgoalMsg,
};
use rgf_ros::msgs::sensor_msgs::JointState;
use rgf_ros::msgs::std_msgs::Header;

/// Why an input message was refused (nothing of it is used).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InputError {
    /// Not in the world frame.
    #[error("frame `{0}` is not the world frame")]
    Frame(String),
    /// An obstacle the controller's conversion refuses (non-finite, bad size, bad type).
    #[error("obstacle {index}: {why}")]
    Obstacle {
        /// Index in the array.
        index: usize,
        /// Why.
        why: String,
    },
    /// Mismatched array lengths or non-finite or negative values in a peer's spheres.
    #[error("peer spheres: {0}")]
    Peer(&'static str),
    /// A peer index beyond the configured peers.
    #[error("no peer {0}")]
    NoPeer(usize),
    /// A grasp candidate with a non-finite value, a non-unit quaternion, an unknown axis,
    /// equal free and approach axes, or an empty or out-of-range interval.
    #[error("grasp candidate: {0}")]
    Candidate(&'static str),
}

fn pose_of(p: &Pose) -> Result<([f64; 3], [f64; 4]), InputError> {
    let (a, o) = (p.position, p.orientation);
    if ![a.x, a.y, a.z, o.x, o.y, o.z, o.w]
        .iter()
        .all(|v| v.is_finite())
    {
        return Err(InputError::Candidate("non-finite pose"));
    }
    let n = (o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w).sqrt();
    if (n - 1.0).abs() > 1e-3 {
        return Err(InputError::Candidate(
            "orientation is not a unit quaternion",
        ));
    }
    Ok(([a.x, a.y, a.z], [o.x, o.y, o.z, o.w]))
}

/// Joint positions in planner order ([`JOINTS`]) from a `sensor_msgs/JointState`, matched
/// by name, with the velocities when the message carries them (one per name); `None` when a
/// joint is missing or a value is not finite.
pub fn joint_state(js: &JointState) -> Option<(Config, Option<Config>)> {
    let mut q = [f64::NAN; NQ];
    let mut qd = [f64::NAN; NQ];
    let with_velocity = js.velocity.len() == js.name.len();
    for (k, name) in JOINTS.iter().enumerate() {
        let i = js.name.iter().position(|n| n == name)?;
        q[k] = *js.position.get(i)?;
        if with_velocity {
            qd[k] = js.velocity[i];
        }
    }
    if !q.iter().all(|v| v.is_finite()) {
        return None;
    }
    let qd = with_velocity.then_some(qd);
    if qd.is_some_and(|v| !v.iter().all(|x| x.is_finite())) {
        return None;
    }
    Some((q, qd))
}

/// A bare pose as a candidate: the configured `[nlp]` interval and axes apply.
pub fn candidate_from_pose(p: &PoseStamped) -> Result<GraspCandidate, InputError> {
    world_frame(&p.header.frame_id)?;
    let (position, orientation) = pose_of(&p.pose)?;
    Ok(GraspCandidate {
        position,
        orientation,
        approach: None,
    })
}

/// An `rgf_msgs/GraspCandidate`: the pose with the object's own interval and axes.
pub fn candidate_from_msg(m: &CandidateMsg) -> Result<GraspCandidate, InputError> {
    world_frame(&m.header.frame_id)?;
    let (position, orientation) = pose_of(&m.pose)?;
    let axis = |a: u8| match a {
        CandidateMsg::AXIS_X => Ok(AxisName::X),
        CandidateMsg::AXIS_Y => Ok(AxisName::Y),
        CandidateMsg::AXIS_Z => Ok(AxisName::Z),
        _ => Err(InputError::Candidate(
            "axis must be AXIS_X, AXIS_Y or AXIS_Z",
        )),
    };
    let (align_axis, approach_axis) = (axis(m.free_axis)?, axis(m.approach_axis)?);
    if align_axis == approach_axis {
        return Err(InputError::Candidate("free and approach axes are the same"));
    }
    let (lo, hi) = (m.angle_min, m.angle_max);
    let pi = std::f64::consts::PI;
    // The NLP's interval (problem.rs): the angle between the tool's and the candidate's
    // approach axes, unsigned (either way about the free axis), so 0 <= min <= max <= pi.
    if !(lo.is_finite() && hi.is_finite() && lo <= hi && lo >= 0.0 && hi <= pi) {
        return Err(InputError::Candidate(
            "interval must satisfy 0 <= angle_min <= angle_max <= pi (the unsigned angle from the approach axis)",
        ));
    }
    Ok(GraspCandidate {
        position,
        orientation,
        approach: Some(Approach {
            angle: [lo, hi],
            align_axis,
            approach_axis,
        }),
    })
}

/// Counters of what the cycle took in and left out.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct CycleStats {
    /// Planes left to the fabric (floors).
    pub planes_left_to_fabric: u64,
    /// Sources (perception, peers) dropped for age.
    pub stale_sources: u64,
    /// Spheres left out by the selection, summed over cycles.
    pub spheres_dropped: u64,
}

type Source = Option<(f64, Vec<Sphere>)>;

/// An obstacle faster than this (m/s) is moving: the planner plans around its protective
/// radius, and recovery does not override the hold it causes.
const MOVING_SPEED: f64 = 0.05;

/// The planner cycle of one robot.
#[derive(Debug)]
pub struct PlannerCycle {
    planner: RecedingPlanner,
    kin: ControllerKin,
    links: Vec<(usize, f64)>,
    horizon_s: f64,
    max_age_s: f64,
    max_obstacles: usize,
    perception: Source,
    peers: Vec<Source>,
    selected: Vec<Sphere>,
    /// Per peer: whether it outranks this robot (its namespace sorts first).
    outranks: Vec<bool>,
    /// Whether a peer that outranks this robot was within `recovery.peer_gap_m` at the last
    /// selection.
    outranked_nearby: bool,
    /// Whether a moving obstacle's protective sphere was within `recovery.peer_gap_m` at
    /// the last selection: the robot holds for it by design (speed and separation).
    moving_nearby: bool,
    /// The protective spheres of the moving obstacles in `perception`.
    perception_moving: Vec<Sphere>,
    /// Per sphere of `perception`, the obstacle it came from (for [`Touch::exempts`]).
    perception_origin: Vec<rgf_controller::fabrics::Obstacle>,
    touch_radius_m: f64,
    ee_frame: usize,
    orientation_constrained: bool,
    recovery: Option<Recovery>,
    /// Counters.
    pub stats: CycleStats,
}

/// What a cycle of [`PlannerCycle::step`] sends.
#[derive(Debug, Clone)]
pub enum Decision {
    /// The NLP's plan.
    Plan(Plan),
    /// A recovery subgoal for the tool ([`crate::recovery`]).
    Recover {
        /// Relaxed or yielding.
        mode: Behaviour,
        /// Tool position (world, m).
        position: Vector3<f64>,
        /// Tool rotation.
        rotation: Matrix3<f64>,
        /// Whether the controller tracks the rotation too (relaxed: as `cycle.orientation_constrained`;
        /// not when backing off).
        orientation_constrained: bool,
    },
}

fn world_frame(f: &str) -> Result<(), InputError> {
    if f.is_empty() || f == "world" || f == "/world" {
        Ok(())
    } else {
        Err(InputError::Frame(f.into()))
    }
}

impl PlannerCycle {
    /// A cycle configured by `planner.toml` for the robot `own` among `peers` (namespaces;
    /// peer `i` of [`Self::take_peer`] is `peers[i]`; the names rank robots for recovery).
    pub fn new(cfg: &NodeConfig, own: &str, peers: &[String]) -> Result<Self, String> {
        let kin = cfg.model()?;
        let planner = RecedingPlanner::new(kin.clone(), cfg.planner());
        let links = cfg
            .nlp
            .collision_links
            .iter()
            .map(|l| {
                kin.frame_index(&l.link)
                    .map(|f| (f, l.radius))
                    .ok_or_else(|| {
                        format!("nlp.collision_links: no link `{}` in the model", l.link)
                    })
            })
            .collect::<Result<_, _>>()?;
        let ee_frame = kin
            .frame_index(&cfg.nlp.ee_frame)
            .ok_or_else(|| format!("nlp.ee_frame: no frame `{}` in the model", cfg.nlp.ee_frame))?;
        Ok(Self {
            planner,
            kin,
            links,
            horizon_s: cfg.safety.moving_obstacle_horizon_s,
            max_age_s: cfg.cycle.obstacle_timeout_s,
            max_obstacles: cfg.nlp.max_obstacles,
            perception: None,
            peers: vec![None; peers.len()],
            selected: Vec::new(),
            outranks: peers.iter().map(|p| p.as_str() < own).collect(),
            outranked_nearby: false,
            moving_nearby: false,
            perception_moving: Vec::new(),
            perception_origin: Vec::new(),
            touch_radius_m: cfg.cycle.touch_radius_m,
            ee_frame,
            orientation_constrained: cfg.cycle.orientation_constrained,
            recovery: cfg.recovery.clone().map(Recovery::new),
            stats: CycleStats::default(),
        })
    }

    /// Takes perception's obstacles received at `now_s` (any monotonic seconds), as planner
    /// spheres (see [`intake`]); `base` is the robot's base position for planes. A refused
    /// message leaves the previous one in place (it still ages).
    pub fn take_obstacles(
        &mut self,
        now_s: f64,
        m: &ObstacleArray,
        base: Vector3<f64>,
    ) -> Result<(), InputError> {
        world_frame(&m.header.frame_id)?;
        let mut out = Vec::new();
        let mut moving = Vec::new();
        let mut origin = Vec::new();
        let mut planes = 0;
        for (index, o) in m.obstacles.iter().enumerate() {
            let why = |e: String| InputError::Obstacle { index, why: e };
            let ob = convert::obstacle(o).map_err(|e| why(format!("{e:?}")))?;
            let before = out.len();
            let res = intake::spheres_of(&ob, self.horizon_s, base, &mut out);
            if ob.velocity.norm() > MOVING_SPEED {
                moving.extend_from_slice(&out[before..]);
            }
            origin.resize(out.len(), ob);
            match res {
                Ok(Intake::LeftToFabric) => planes += 1,
                Ok(Intake::Spheres(_)) => {}
                Err(e) => return Err(why(e.to_string())),
            }
        }
        self.stats.planes_left_to_fabric += planes;
        self.perception = Some((now_s, out));
        self.perception_moving = moving;
        self.perception_origin = origin;
        Ok(())
    }

    /// Takes peer `i`'s published proxy spheres, received at `now_s`.
    pub fn take_peer(
        &mut self,
        i: usize,
        now_s: f64,
        m: &CollisionSpheres,
    ) -> Result<(), InputError> {
        world_frame(&m.header.frame_id)?;
        if i >= self.peers.len() {
            return Err(InputError::NoPeer(i));
        }
        if m.radii.len() != m.centers.len() {
            return Err(InputError::Peer("centers and radii differ in length"));
        }
        let ok = m
            .centers
            .iter()
            .zip(&m.radii)
            .all(|(c, r)| [c.x, c.y, c.z, *r].iter().all(|v| v.is_finite()) && *r >= 0.0);
        if !ok {
            return Err(InputError::Peer("non-finite value or negative radius"));
        }
        let v = m
            .centers
            .iter()
            .zip(&m.radii)
            .map(|(c, r)| Sphere {
                center: [c.x, c.y, c.z],
                radius: *r,
            })
            .collect();
        self.peers[i] = Some((now_s, v));
        Ok(())
    }

    /// The spheres the last [`Self::plan`] gave the NLP.
    pub fn selected(&self) -> &[Sphere] {
        &self.selected
    }

    /// The planner (its problem for diagnostics, its reset).
    pub fn planner(&self) -> &RecedingPlanner {
        &self.planner
    }

    /// Ages the sources at `now_s` and keeps the `nlp.max_obstacles` spheres nearest to any
    /// collision link at `q`, but none of perception's that `touch` exempts.
    fn select(&mut self, now_s: f64, q: &Config, touch: Touch) {
        let max_age = self.max_age_s;
        let mut expired = 0;
        for s in std::iter::once(&mut self.perception).chain(self.peers.iter_mut()) {
            if s.as_ref().is_some_and(|(t, _)| now_s - t > max_age) {
                *s = None;
                expired += 1;
            }
        }
        self.stats.stale_sources += expired;
        self.kin.update(q);
        let (mut p, mut j) = (Vector3::zeros(), Jac3::zeros());
        let mut links = Vec::with_capacity(self.links.len());
        for &(f, r) in &self.links {
            self.kin.point(f, &mut p, &mut j);
            links.push((p, r));
        }
        let gap = |o: &Sphere| {
            links
                .iter()
                .map(|(p, r)| (Vector3::from(o.center) - p).norm() - r - o.radius)
                .fold(f64::INFINITY, f64::min)
        };
        if let Some(near) = self.recovery.as_ref().map(|r| r.config().peer_gap_m) {
            self.outranked_nearby = self.peers.iter().zip(&self.outranks).any(|(p, &o)| {
                o && p
                    .as_ref()
                    .is_some_and(|(_, v)| v.iter().any(|s| gap(s) <= near))
            });
            self.moving_nearby =
                self.perception.is_some() && self.perception_moving.iter().any(|s| gap(s) <= near);
        }
        let origin = &self.perception_origin;
        let exempt = |k: usize| origin.get(k).is_some_and(|o| touch.exempts(o));
        let seen = self.perception.iter().flat_map(|(_, v)| {
            v.iter()
                .enumerate()
                .filter(|&(k, _)| !exempt(k))
                .map(|(_, o)| o)
        });
        let peers = self.peers.iter().flatten().flat_map(|(_, v)| v.iter());
        let mut all: Vec<(f64, Sphere)> = seen.chain(peers).map(|o| (gap(o), *o)).collect();
        // Stable: ties keep input order.
        all.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.stats.spheres_dropped += all.len().saturating_sub(self.max_obstacles) as u64;
        self.selected.clear();
        self.selected
            .extend(all.into_iter().take(self.max_obstacles).map(|(_, o)| o));
    }

    /// One cycle at `now_s` from joint positions `q` (planner order) toward `candidate`.
    /// `Err`: no plan, send nothing.
    pub fn plan(
        &mut self,
        now_s: f64,
        q: &Config,
        candidate: &GraspCandidate,
    ) -> Result<Plan, PlanError> {
        self.select(now_s, q, self.touch(candidate));
        self.planner
            .update(&CurrentConfig { q: *q }, candidate, &self.selected)
    }

    /// One cycle with recovery: [`Self::plan`], and after a long run of failures a recovery
    /// subgoal instead of nothing ([`crate::recovery`]). `Err`: no plan and no recovery yet,
    /// send nothing. Without `[recovery]` it is [`Self::plan`].
    pub fn step(
        &mut self,
        now_s: f64,
        q: &Config,
        candidate: &GraspCandidate,
    ) -> Result<Decision, PlanError> {
        let yielding = self
            .recovery
            .as_mut()
            .and_then(|r| r.yielding(now_s).map(|target| (target, r.mode())));
        if let Some((target, mode)) = yielding {
            self.select(now_s, q, self.touch(candidate));
            return Ok(self.backing_off(target, mode));
        }
        let res = self.plan(now_s, q, candidate);
        let (mut tool, mut j) = (Vector3::zeros(), Jac3::zeros());
        self.kin.point(self.ee_frame, &mut tool, &mut j);
        let seen = Seen {
            outranked_nearby: self.outranked_nearby,
            moving_nearby: self.moving_nearby,
            tool: tool.into(),
            object: candidate.position,
        };
        let mode = self.recovery.as_mut().map_or(Behaviour::Planning, |r| {
            r.after_cycle(now_s, res.is_ok(), &seen)
        });
        match mode {
            Behaviour::Planning => res.map(Decision::Plan),
            Behaviour::Relaxed => {
                let o = rgf_controller::quat::unit(candidate.orientation);
                Ok(Decision::Recover {
                    mode,
                    position: Vector3::from(candidate.position),
                    rotation: o.to_rotation_matrix().into_inner(),
                    orientation_constrained: self.orientation_constrained,
                })
            }
            Behaviour::Yielding { target, .. } => Ok(self.backing_off(target, mode)),
        }
    }

    /// Where the hand may touch when it goes for `candidate`.
    fn touch(&self, candidate: &GraspCandidate) -> Touch {
        Touch {
            point: candidate.position,
            radius: self.touch_radius_m,
        }
    }

    /// The yield's subgoal (`mode`): the tool toward `target`, in its rotation at the last
    /// selection, orientation free.
    fn backing_off(&self, target: [f64; 3], mode: Behaviour) -> Decision {
        Decision::Recover {
            mode,
            position: Vector3::from(target),
            rotation: self.kin.rotation(self.ee_frame),
            orientation_constrained: false,
        }
    }

    /// Whether the robot waits by design at the last selection, which is not failing: a
    /// moving obstacle's protective sphere is near (speed and separation), or a peer that
    /// outranks it is within `recovery.peer_gap_m` (the decentralized rule lets that one
    /// go first).
    pub fn waiting(&self) -> bool {
        self.moving_nearby || self.outranked_nearby
    }

    /// The robot model this cycle plans with (the one planner.toml's `robot` names).
    pub fn model(&self) -> &ControllerKin {
        &self.kin
    }

    /// Recovery counters (zero without `[recovery]`).
    pub fn recovery_stats(&self) -> crate::recovery::RecoveryStats {
        self.recovery.as_ref().map(|r| r.stats).unwrap_or_default()
    }
}

/// The `rgf_msgs/Subgoal` the node publishes for a plan: the tool pose (`position`,
/// `rotation`, normally FK(q_T)), valid for `validity_s` from `stamp`; where the hand may
/// touch (`None`: nowhere, sent as radius 0).
pub fn subgoal_msg(
    seq: u64,
    stamp: builtin::Time,
    validity_s: f64,
    (position, rotation): (&Vector3<f64>, &Matrix3<f64>),
    orientation_constrained: bool,
    touch: Option<Touch>,
    q_final: &Config,
) -> SubgoalMsg {
    let [x, y, z, w] = rgf_controller::quat::from_rotation(rotation);
    let point = |p: [f64; 3]| Point {
        x: p[0],
        y: p[1],
        z: p[2],
    };
    SubgoalMsg {
        header: Header::new(stamp, "world"),
        seq,
        valid_until: builtin::Time::from_nanos(stamp.to_nanos() + (validity_s * 1e9) as i64),
        pose: Pose {
            position: point((*position).into()),
            orientation: Quaternion { x, y, z, w },
        },
        orientation_constrained,
        joint_names: JOINTS.iter().map(|s| s.to_string()).collect(),
        q_final: q_final.to_vec(),
        touch_point: point(touch.map_or([0.0; 3], |t| t.point)),
        touch_radius: touch.map_or(0.0, |t| t.radius),
    }
}

/// Where the hand may touch this cycle, one rule for the node and rgf-sim: with a task
/// leading, where it works ([`Task::touch`]); otherwise at the grasp candidate; within
/// `radius_m` of that point, nowhere without one.
pub fn hand_touch(
    task: Option<&Task>,
    candidate: Option<[f64; 3]>,
    radius_m: f64,
) -> Option<Touch> {
    let point = match task {
        Some(t) => t.touch(),
        None => candidate,
    };
    point.map(|point| Touch {
        point,
        radius: radius_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn config(recovery: bool) -> NodeConfig {
        let p = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/planner.toml");
        let mut c = NodeConfig::load(Path::new(p)).unwrap();
        assert!(
            c.recovery.is_some(),
            "the deployed file configures recovery"
        );
        if !recovery {
            c.recovery = None;
        }
        c
    }

    /// The spheres a candidate's touch leaves out of the selection: perception's static ones
    /// no larger than `cycle.touch_radius_m` (0.05), centred within it of the candidate;
    /// not one larger, moving or farther away.
    #[test]
    fn the_object_at_the_candidate_is_not_in_the_plans_way() {
        use rgf_controller::fabrics::{Obstacle, Shape};
        let mut cycle = PlannerCycle::new(&config(false), "robot1", &[]).unwrap();
        let at = |x: f64, radius: f64| {
            Obstacle::fixed(Shape::Sphere {
                center: Vector3::new(x, 0.0, 0.55),
                radius,
            })
        };
        let mut moving = at(0.8, 0.02);
        moving.velocity = Vector3::new(0.0, 0.01, 0.0);
        let obstacles = [
            at(0.8, 0.02),  // the object: left out
            at(0.83, 0.03), // centred 3 cm off, no larger: left out
            at(1.1, 0.02),  // the neighbour
            at(0.8, 0.08),  // larger than the touch
            moving,
        ];
        let m = ObstacleArray {
            header: Header::new(builtin::Time::from_nanos(0), "world"),
            obstacles: obstacles.iter().map(convert::obstacle_msg).collect(),
        };
        cycle.take_obstacles(0.0, &m, Vector3::zeros()).unwrap();
        let candidate = GraspCandidate {
            position: [0.8, 0.0, 0.55],
            orientation: [0.0, 0.0, 0.0, 1.0],
            approach: None,
        };
        // What `plan` gives the NLP.
        cycle.select(0.0, &[0.0; 9], cycle.touch(&candidate));
        let kept: Vec<([f64; 3], f64)> = cycle
            .selected()
            .iter()
            .map(|s| (s.center, s.radius))
            .collect();
        assert_eq!(kept.len(), 3, "{kept:?}");
        assert!(kept.contains(&([1.1, 0.0, 0.55], 0.02)), "{kept:?}");
        assert!(kept.contains(&([0.8, 0.0, 0.55], 0.08)), "{kept:?}");
        assert!(kept
            .iter()
            .any(|s| s.0 == [0.8, 0.0, 0.55] && s.1 > 0.02 && s.1 < 0.08));
        // With the grasp 1 m away all five are kept.
        let far = GraspCandidate {
            position: [1.8, 0.0, 0.55],
            ..candidate
        };
        cycle.select(0.0, &[0.0; 9], cycle.touch(&far));
        assert_eq!(cycle.selected().len(), 5);
    }

    /// A grasp 5 m above the floor: no plan exists.
    fn out_of_reach() -> GraspCandidate {
        GraspCandidate {
            position: [1.0, 0.0, 5.0],
            orientation: [0.0, 0.0, 0.0, 1.0],
            approach: None,
        }
    }

    /// A peer's sphere 0.3 m in front of the chassis.
    fn peer_beside() -> CollisionSpheres {
        CollisionSpheres {
            header: Header::new(builtin::Time::from_nanos(0), "world"),
            robot: "peer".into(),
            centers: vec![Point {
                x: 0.9,
                y: 0.0,
                z: 0.3,
            }],
            radii: vec![0.25],
            velocities: Vec::new(),
        }
    }

    /// Steps at 10 Hz for 3 s (the peer, if any, re-published each cycle); the decisions.
    fn run(cycle: &mut PlannerCycle, peer: bool) -> Vec<Result<Decision, PlanError>> {
        (0..30)
            .map(|k| {
                let t = 0.1 * k as f64;
                if peer {
                    cycle.take_peer(0, t, &peer_beside()).unwrap();
                }
                cycle.step(t, &[0.0; 9], &out_of_reach())
            })
            .collect()
    }

    #[test]
    fn without_recovery_no_plan_sends_nothing() {
        let mut c = PlannerCycle::new(&config(false), "robot0", &[]).unwrap();
        assert!(run(&mut c, false).iter().all(|d| d.is_err()));
        assert_eq!(c.recovery_stats(), Default::default());
    }

    /// Negative case first: the first after_s of cycles send nothing; then the candidate
    /// itself goes to the fabric.
    #[test]
    fn no_plan_for_after_s_goes_relaxed_toward_the_candidate() {
        let mut c = PlannerCycle::new(&config(true), "robot0", &[]).unwrap();
        let d = run(&mut c, false);
        let first = d.iter().position(|d| d.is_ok()).expect("a recovery");
        assert!(
            (19..=21).contains(&first),
            "after_s = 2 s at 10 Hz: {first}"
        );
        assert!(d[..first].iter().all(|d| d.is_err()));
        for x in &d[first..] {
            let Ok(Decision::Recover { mode, position, .. }) = x else {
                panic!("{x:?}");
            };
            assert_eq!(*mode, Behaviour::Relaxed);
            assert_eq!(position.as_slice(), &out_of_reach().position);
        }
        assert_eq!(c.recovery_stats().relaxed, 1);
    }

    /// Two robots that block each other: the one the peer outranks backs off (away from
    /// the object, orientation free); the one that outranks goes relaxed.
    #[test]
    fn the_outranked_robot_yields_the_other_goes_relaxed() {
        let mut low = PlannerCycle::new(&config(true), "robot1", &["robot0".into()]).unwrap();
        let last = run(&mut low, true).pop().unwrap();
        let Ok(Decision::Recover {
            mode: Behaviour::Yielding { .. },
            position,
            orientation_constrained: false,
            ..
        }) = last
        else {
            panic!("{last:?}");
        };
        // The tool backs off from the object at x = 1: toward -x.
        low.kin.update(&[0.0; 9]);
        let (mut tool, mut j) = (Vector3::zeros(), Jac3::zeros());
        low.kin.point(low.ee_frame, &mut tool, &mut j);
        assert!(position.x < tool.x - 0.4, "{position} from {tool}");
        assert_eq!(low.recovery_stats().yields, 1);

        let mut high = PlannerCycle::new(&config(true), "robot0", &["robot1".into()]).unwrap();
        let last = run(&mut high, true).pop().unwrap();
        assert!(
            matches!(
                last,
                Ok(Decision::Recover {
                    mode: Behaviour::Relaxed,
                    ..
                })
            ),
            "{last:?}"
        );
    }
}
