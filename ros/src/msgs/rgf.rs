//! `rgf_msgs` (`deploy/ros/rgf_msgs/msg/`).

use super::*;
use geometry_msgs::{Point, Pose, Vector3};

/// `rgf_msgs/Subgoal`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Subgoal {
    /// stamp: when planned; frame_id: world.
    pub header: std_msgs::Header,
    /// Strictly increasing.
    pub seq: u64,
    /// Tracked until then.
    pub valid_until: builtin::Time,
    /// Tool-frame pose.
    pub pose: Pose,
    /// Whether the orientation is tracked too.
    pub orientation_constrained: bool,
    /// Names of `q_final`.
    pub joint_names: Vec<String>,
    /// q_T.
    pub q_final: Vec<f64>,
    /// Where the hand may touch (with `touch_radius`).
    pub touch_point: Point,
    /// 0: nowhere; else static spheres no larger than it, centred within it of
    /// `touch_point`, m.
    pub touch_radius: f64,
}
ros_type!(Subgoal, "rgf_msgs", "Subgoal");

/// `rgf_msgs/Obstacle`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Obstacle {
    /// `SPHERE`, `BOX`, `CAPSULE`, `PLANE`.
    #[serde(rename = "type")]
    pub type_: u8,
    /// Centre / orientation / capsule end a.
    pub pose: Pose,
    /// Box half extents.
    pub half_extents: Vector3,
    /// Sphere, capsule radius.
    pub radius: f64,
    /// Capsule end b.
    pub point_b: Point,
    /// Plane normal.
    pub normal: Vector3,
    /// Plane offset.
    pub offset: f64,
    /// Velocity.
    pub velocity: Vector3,
    /// Acceleration.
    pub acceleration: Vector3,
}

impl Obstacle {
    /// Sphere.
    pub const SPHERE: u8 = 0;
    /// Box.
    pub const BOX: u8 = 1;
    /// Capsule.
    pub const CAPSULE: u8 = 2;
    /// Plane.
    pub const PLANE: u8 = 3;
}

/// `rgf_msgs/ObstacleArray`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ObstacleArray {
    /// stamp: observation time.
    pub header: std_msgs::Header,
    /// Obstacles.
    pub obstacles: Vec<Obstacle>,
}
ros_type!(ObstacleArray, "rgf_msgs", "ObstacleArray");

/// `rgf_msgs/CollisionSpheres`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CollisionSpheres {
    /// stamp: measurement time.
    pub header: std_msgs::Header,
    /// Namespace of the robot.
    pub robot: String,
    /// Centres.
    pub centers: Vec<Point>,
    /// Radii.
    pub radii: Vec<f64>,
    /// Centre velocities.
    pub velocities: Vec<Vector3>,
}
ros_type!(CollisionSpheres, "rgf_msgs", "CollisionSpheres");

/// `rgf_msgs/GraspCandidate`: one object's grasp pose and how it may be approached.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GraspCandidate {
    /// stamp: observation time; frame_id: world.
    pub header: std_msgs::Header,
    /// Object id (may be empty).
    pub object: String,
    /// The grasp frame p⁻ (world).
    pub pose: Pose,
    /// `AXIS_*`: the candidate's axis the tool aligns with (the grasp may turn about it).
    pub free_axis: u8,
    /// `AXIS_*`: the candidate's axis the tool approaches along.
    pub approach_axis: u8,
    /// Approach-angle interval about the free axis, min (rad).
    pub angle_min: f64,
    /// … max (rad).
    pub angle_max: f64,
}

impl GraspCandidate {
    /// The candidate frame's x axis.
    pub const AXIS_X: u8 = 0;
    /// y axis.
    pub const AXIS_Y: u8 = 1;
    /// z axis.
    pub const AXIS_Z: u8 = 2;
}
ros_type!(GraspCandidate, "rgf_msgs", "GraspCandidate");

/// `rgf_msgs/GripperCommand`: a gripper position and effort, task layer → controller.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GripperCommand {
    /// stamp: when sent.
    pub header: std_msgs::Header,
    /// Strictly increasing.
    pub seq: u64,
    /// Stroke fraction, 0 open .. 1 closed.
    pub position: f64,
    /// Effort, 0 .. 1 of the rated effort.
    pub max_effort: f64,
}
ros_type!(GripperCommand, "rgf_msgs", "GripperCommand");

/// `rgf_msgs/GripperState`: the gripper as the loop read it, controller → task layer.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GripperState {
    /// stamp: the tick it was read at.
    pub header: std_msgs::Header,
    /// Measured stroke fraction.
    pub position: f64,
    /// Commanded stroke fraction.
    pub target: f64,
    /// A command is being carried out.
    pub moving: bool,
    /// An object is held.
    pub held: bool,
    /// The driver faulted (the loop is stopping).
    pub fault: bool,
    /// The last accepted command's `seq` (0: none).
    pub last_seq: u64,
}
ros_type!(GripperState, "rgf_msgs", "GripperState");

/// `rgf_msgs/PickPlaceJob`: one object to move, where it lies and where it goes.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PickPlaceJob {
    /// How it is grasped (`grasp.object` names it).
    pub grasp: GraspCandidate,
    /// The grasp frame at its place, with its own interval.
    pub place: GraspCandidate,
}
ros_type!(PickPlaceJob, "rgf_msgs", "PickPlaceJob");

/// `rgf_msgs/PickPlaceTask`: objects to move in order, → the planner's task layer.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PickPlaceTask {
    /// stamp: when sent; frame_id: world.
    pub header: std_msgs::Header,
    /// Strictly increasing across tasks.
    pub seq: u64,
    /// The jobs, in order.
    pub jobs: Vec<PickPlaceJob>,
}
ros_type!(PickPlaceTask, "rgf_msgs", "PickPlaceTask");

/// `rgf_msgs/TaskState`: the task layer's phase and counts (each planner cycle while a
/// task runs, and at its end).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TaskState {
    /// stamp: the planner cycle.
    pub header: std_msgs::Header,
    /// The task taken last.
    pub task_seq: u64,
    /// The phase (`approach` … `home`; empty: it ended).
    pub phase: String,
    /// The current job's index.
    pub job: u32,
    /// Its object.
    pub object: String,
    /// The hand holds an object.
    pub held: bool,
    /// Jobs in the task.
    pub jobs: u32,
    /// Jobs placed.
    pub placed: u32,
    /// Jobs timed out.
    pub timeouts: u32,
    /// Jobs whose every grasp closed on nothing.
    pub grasp_failures: u32,
    /// Jobs whose object was lost after Close.
    pub drops: u32,
    /// Grasps retried.
    pub retries: u32,
    /// Ended holding its object.
    pub stopped_holding: bool,
    /// Ended on a lost object.
    pub stopped_dropped: bool,
    /// The tool got home after the last job.
    pub home_reached: bool,
}
ros_type!(TaskState, "rgf_msgs", "TaskState");
