//! Pick and place in a run: the task layer per robot that has jobs — the node's
//! [`TaskDriver`], given its jobs as the node is (an `rgf_msgs/PickPlaceTask` through
//! [`take_task`]) — and the simulated objects it moves.
//!
//! The task sees the tool pose at the measured state and the gripper as the controller's
//! loop last read it, through the `rgf_msgs/GripperState` the bridge would publish and the
//! node's [`gripper_observed`] (`None` after a driver fault); its gripper commands go
//! to the controller as `rgf_msgs/GripperCommand` through the bridge's conversion
//! ([`rgf_controller::ros::gripper::request`]) and the loop's gripper lane, to the mock
//! gripper (the real Kortex driver over a simulated GripperActionController).
//!
//! Objects: an object lies where it was put. When its grasp point is within the task's
//! `reach_m` of the tool of a robot whose hand is not carrying, it is between that hand's
//! fingers (the mock gripper closes on its width). A hand that reports held picks up the
//! object between its fingers: the object then moves rigidly with the tool. When the hand
//! no longer reports held the object stays where it is (no gravity is modelled); outside
//! the Open phase that is a drop. An object lying still is an obstacle perception reports
//! (a sphere of its width, [`object_shape`]); the hand of the robot working on it may touch
//! it (the subgoal's touch), nothing else should. A robot touching one it was not to is
//! scored as a knock (`sim/knock.rs`), and the object stays where it lies (objects are not
//! pushed, and not obstacles to each other).
//!
//! Scored per object with a place: placed = its grasp point within the scene's
//! `success.position_tolerance_m` of the place and its free axis within
//! `success.angle_tolerance_rad` of the place's, not carried, at the end.

use super::carried::{CarriedContact, CarriedContacts};
use super::knock::{Knocks, ObjectView, Working};
use super::scenario::Scene;
use super::world::{object_shape, World};
use crate::task::drive::{gripper_observed, take_task, Step, TaskDriver};
use crate::task::{JobOutcome, Observation, TaskConfig, TaskStats};
use nalgebra::{Matrix3, Vector3};
use rgf_controller::fabrics::Obstacle;
use rgf_controller::kinematics::Data;
use rgf_controller::model::Model;
use rgf_hal::mock::gripper::MockGripper;
use rgf_ros::msgs::builtin;
use rgf_ros::msgs::rgf::{
    GripperCommand as GripperCommandMsg, GripperState as GripperStateMsg, PickPlaceJob,
    PickPlaceTask,
};
use rgf_ros::msgs::std_msgs::Header;
use serde::Serialize;

/// The objects of a run, where they are now.
#[derive(Debug, Clone)]
pub(super) struct Objects {
    /// Grasp point and frame (world).
    pub pose: Vec<(Vector3<f64>, Matrix3<f64>)>,
    /// Which robot carries it.
    pub carried_by: Vec<Option<usize>>,
    /// Width between the fingers (m).
    pub width_m: Vec<f64>,
    /// Robots touching objects they were not to (`sim/knock.rs`).
    knocks: Knocks,
    /// What carried objects touch (`sim/carried.rs`).
    carried: CarriedContacts,
}

impl Objects {
    pub fn new(scene: &Scene, model: &Model<9>) -> Self {
        Self {
            knocks: Knocks::new(model, scene.objects.len(), scene.robots.len()),
            carried: CarriedContacts::new(scene.robots.len()),
            pose: scene
                .objects
                .iter()
                .map(|o| (o.position, o.rotation))
                .collect(),
            carried_by: vec![None; scene.objects.len()],
            width_m: scene.objects.iter().map(|o| o.width_m).collect(),
        }
    }

    /// The objects lying still (not carried), as perception reports them.
    pub fn lying(&self) -> Vec<Obstacle> {
        self.pose
            .iter()
            .zip(&self.width_m)
            .zip(&self.carried_by)
            .filter(|(_, by)| by.is_none())
            .map(|((&(p, _), &w), _)| object_shape(p, w))
            .collect()
    }

    /// One tick of the objects' scoring — knocks, carried objects' contacts — from the
    /// world and each robot's kinematics and what it works on.
    pub fn score_tick(
        &mut self,
        t: f64,
        model: &Model<9>,
        world: &World,
        robots: &[(&Data<9>, Working)],
    ) {
        let view = ObjectView {
            pose: &self.pose,
            width_m: &self.width_m,
            carried_by: &self.carried_by,
        };
        self.knocks.tick(t, model, view, robots);
        self.carried.tick(t, model, world, view, robots);
    }
}

/// One robot's task and hand.
#[derive(Debug)]
pub(super) struct Hand {
    /// The task, as the node runs it.
    pub driver: TaskDriver,
    /// The scene object of each job.
    objects: Vec<usize>,
    reach_m: f64,
    /// The object carried, and its pose in the tool frame.
    carried: Option<(usize, Vector3<f64>, Matrix3<f64>)>,
    /// A gripper command for the controller's next tick.
    pub pending: Option<GripperCommandMsg>,
    /// The last gripper command the bridge accepted.
    pub last_seq: Option<u64>,
    /// The controller's last `rgf_msgs/GripperState` (as its topic carries it).
    pub state: Option<GripperStateMsg>,
    /// Objects released outside the Open phase.
    pub drops: u32,
}

/// Robot `r`'s task as its `rgf_msgs/PickPlaceTask` (its object then its `then` objects,
/// each grasped where it lies and placed as its frame translated to its place), and the
/// scene object of each job; `None` if its object has no place.
pub(super) fn task_msg(scene: &Scene, r: usize) -> Option<(PickPlaceTask, Vec<usize>)> {
    let robot = &scene.robots[r];
    let stamp = builtin::Time::from_nanos(0);
    let mut jobs = Vec::new();
    let mut objects = Vec::new();
    for &k in std::iter::once(&robot.object).chain(&robot.then) {
        let o = &scene.objects[k];
        let grasp = super::world::candidate_msg(o, stamp);
        let mut place = grasp.clone();
        let at = o.place?;
        (
            place.pose.position.x,
            place.pose.position.y,
            place.pose.position.z,
        ) = (at.x, at.y, at.z);
        jobs.push(PickPlaceJob { grasp, place });
        objects.push(k);
    }
    let header = Header::new(stamp, "world");
    Some((
        PickPlaceTask {
            header,
            seq: 1,
            jobs,
        },
        objects,
    ))
}

impl Hand {
    /// The hand of a robot given `task` (its jobs' scene objects `objects`), through the
    /// node's checks.
    pub fn new(
        cfg: TaskConfig,
        (task, objects): (PickPlaceTask, Vec<usize>),
    ) -> Result<Self, String> {
        // As the node takes it: the hand is not heard yet at the start.
        let mut driver = None;
        take_task(&mut driver, Some(cfg), &task, 0.0, 0, None).map_err(|e| e.to_string())?;
        Ok(Self {
            driver: driver.ok_or("the task was not taken")?,
            objects,
            reach_m: cfg.reach_m,
            carried: None,
            pending: None,
            last_seq: None,
            state: None,
            drops: 0,
        })
    }

    /// The scene object of its current job, and the phase (`None`: none, or going home).
    pub fn working(&self) -> Working {
        let (job, phase) = self.driver.task.current()?;
        self.objects.get(job).map(|&o| (o, phase))
    }

    /// The task's cycle at `t`, from the tool pose and the last gripper state: what to
    /// plan toward; a gripper command becomes the message the controller receives next.
    pub fn begin(
        &mut self,
        t: f64,
        stamp: builtin::Time,
        tool: (Vector3<f64>, Matrix3<f64>),
        waiting: bool,
    ) -> Step {
        let obs = Observation {
            tool_position: tool.0,
            tool_rotation: tool.1,
            gripper: self.state.as_ref().and_then(gripper_observed),
            waiting,
        };
        let step = self.driver.begin(t, &obs);
        let heard_seq = self.state.as_ref().map(|m| m.last_seq);
        if let Some(m) = self.driver.gripper_command(stamp, t, heard_seq) {
            self.pending = Some(m);
        }
        step
    }

    /// One tick of the objects for robot `me`, after its loop body: what lies between its
    /// fingers goes to the mock gripper; a held object follows the tool; a released one
    /// stays.
    pub fn objects_tick(
        &mut self,
        me: usize,
        objects: &mut Objects,
        tool: (Vector3<f64>, Matrix3<f64>),
        gripper: &mut MockGripper,
        held: bool,
    ) {
        let (p, r) = tool;
        match self.carried {
            Some((k, op, or)) if held => objects.pose[k] = (p + r * op, r * or),
            Some((k, _, _)) => {
                objects.carried_by[k] = None;
                self.carried = None;
                let phase = self.driver.task.current().map(|c| c.1);
                if phase != Some(crate::task::Phase::Open) {
                    self.drops += 1;
                }
            }
            None => {
                let between = (0..objects.pose.len()).find(|&k| {
                    objects.carried_by[k].is_none()
                        && (objects.pose[k].0 - p).norm() <= self.reach_m
                });
                if held {
                    if let Some(k) = between {
                        let (op, or) = objects.pose[k];
                        objects.carried_by[k] = Some(me);
                        self.carried = Some((k, r.transpose() * (op - p), r.transpose() * or));
                    }
                }
                let width = match self.carried {
                    Some((k, _, _)) => Some(objects.width_m[k]),
                    None => between.map(|k| objects.width_m[k]),
                };
                gripper.set_object(width);
            }
        }
    }
}

/// Pick-and-place figures of one robot.
#[derive(Debug, Clone, Default, Serialize)]
pub struct PickResult {
    /// Objects it was to move.
    pub objects: usize,
    /// Of them, placed (within the scene's success tolerances of their place at the end).
    pub placed: usize,
    /// Objects released outside the Open phase.
    pub drops: u32,
    /// Objects on a table it touched without working on them (`sim/knock.rs`).
    pub knocks: u32,
    /// Each knock: when, which object, in which phase, by the hand or another link.
    pub knock_events: Vec<super::knock::Knock>,
    /// Each contact start of an object it carried with something (`sim/carried.rs`: the
    /// robot does not know what it holds, so nothing keeps it clear).
    pub carried_contacts: Vec<CarriedContact>,
    /// The task's counters.
    pub task: TaskStats,
    /// Per ended job: (object, outcome, seconds it took).
    pub outcomes: Vec<(usize, JobOutcome, f64)>,
    /// The phase it was in at the end (`None`: every job ended).
    pub phase_at_end: Option<crate::task::Phase>,
    /// Per object (its jobs' order): distance of its grasp point from its place and angle
    /// of its free axis from the place's, at the end (m, rad).
    pub place_error: Vec<(f64, f64)>,
}

/// The figures of robot `me`'s hand at the end.
pub(super) fn result(scene: &Scene, objects: &Objects, hand: &Hand, me: usize) -> PickResult {
    let robot = &scene.robots[me];
    let mine: Vec<usize> = std::iter::once(robot.object)
        .chain(robot.then.iter().copied())
        .collect();
    let place_error: Vec<(f64, f64)> = mine
        .iter()
        .map(|&k| {
            let o = &scene.objects[k];
            let (p, r) = objects.pose[k];
            let axis = r
                .column(0)
                .dot(&o.rotation.column(0))
                .clamp(-1.0, 1.0)
                .acos();
            (
                o.place.map_or(f64::INFINITY, |place| (p - place).norm()),
                axis,
            )
        })
        .collect();
    let placed = mine
        .iter()
        .zip(&place_error)
        .filter(|(&k, &(d, a))| {
            objects.carried_by[k].is_none()
                && d <= scene.success.position_tolerance_m
                && a <= scene.success.angle_tolerance_rad
        })
        .count();
    let task = &hand.driver.task;
    PickResult {
        objects: mine.len(),
        placed,
        drops: hand.drops,
        knocks: objects.knocks.events[me].len() as u32,
        knock_events: objects.knocks.events[me].clone(),
        carried_contacts: objects.carried.events[me].clone(),
        task: task.stats,
        outcomes: task
            .outcomes()
            .iter()
            .map(|&(j, o, s)| (hand.objects[j], o, s))
            .collect(),
        phase_at_end: task.current().map(|c| c.1),
        place_error,
    }
}

/// A pick-and-place robot's outcome: 1 when it placed every object (a collision, −1, or a
/// HAL fault, −3, stands), −2 otherwise; a grasp-only robot's is left as it is.
pub(super) fn success(mut r: super::result::RobotResult) -> super::result::RobotResult {
    if let Some(p) = &r.pick {
        if r.success == 1 || r.success == -2 {
            r.success = if p.placed == p.objects { 1 } else { -2 };
        }
    }
    r
}
