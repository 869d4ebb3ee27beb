//! The world of a scene at a time: the exact shapes (ground truth), and what the world
//! publishes to the robots — perception's `rgf_msgs/ObstacleArray` (tables as boxes, people
//! as capsules or spheres with their velocity, static spheres, the objects lying on the
//! tables as spheres) and each object's `rgf_msgs/GraspCandidate`. The in-process
//! simulator and the DDS world process publish the same messages; the robots take them in
//! through their real conversion code.
//!
//! ROS time in a simulation is [`ROS_EPOCH_NS`] plus the loop clock.

use super::person::ScenePerson;
use super::scenario::{PersonShape, Scene, SceneObject};
use nalgebra::Vector3;
use rgf_controller::fabrics::{Obstacle, Shape};
use rgf_controller::ros::convert::{obstacle_msg, TimeMap};
use rgf_hal::Time;
use rgf_ros::msgs::builtin;
use rgf_ros::msgs::geometry_msgs::{Point, Pose, Quaternion};
use rgf_ros::msgs::rgf::{GraspCandidate, ObstacleArray};
use rgf_ros::msgs::std_msgs::Header;

/// ROS time at loop time zero in a simulation (2027-01-15, ns since the epoch).
pub const ROS_EPOCH_NS: i64 = 1_800_000_000_000_000_000;

/// The ROS ↔ loop time map of a simulation at `now`.
pub fn time_map(now: Time) -> TimeMap {
    TimeMap::new(ROS_EPOCH_NS + now.as_duration().as_nanos() as i64, now)
}

/// A person's exact shapes at `xy` (moving at `v`).
pub fn person_shapes(p: &ScenePerson, xy: [f64; 2], v: [f64; 2]) -> Vec<Obstacle> {
    let r = p.radius;
    let velocity = Vector3::new(v[0], v[1], 0.0);
    let shapes: Vec<Shape> = match p.shape {
        PersonShape::Capsule => vec![Shape::Capsule {
            a: Vector3::new(xy[0], xy[1], r),
            b: Vector3::new(xy[0], xy[1], p.height - r),
            radius: r,
        }],
        PersonShape::Spheres => {
            let n = ((p.height - 2.0 * r) / r).ceil().max(0.0) as usize + 1;
            (0..n)
                .map(|k| Shape::Sphere {
                    center: Vector3::new(
                        xy[0],
                        xy[1],
                        r + (p.height - 2.0 * r) * k as f64 / (n.max(2) - 1) as f64,
                    ),
                    radius: r,
                })
                .collect()
        }
    };
    shapes
        .into_iter()
        .map(|shape| Obstacle {
            shape,
            velocity,
            acceleration: Vector3::zeros(),
        })
        .collect()
}

/// The world at one time.
#[derive(Debug, Clone)]
pub struct World {
    /// Tables (boxes).
    pub tables: Vec<Obstacle>,
    /// Static spheres.
    pub spheres: Vec<Obstacle>,
    /// People's shapes, per person.
    pub people: Vec<Vec<Obstacle>>,
    /// People's [x, y] and [vx, vy].
    pub people_xy: Vec<([f64; 2], [f64; 2])>,
    /// The objects lying still (not carried), as perception reports them: spheres of
    /// diameter their width about their grasp points ([`object_shape`]). Not in
    /// [`Self::obstacles`]: touching one is scored as a knock (`sim/knock.rs`), not a
    /// contact.
    pub objects: Vec<Obstacle>,
}

/// How perception reports an object lying still: a sphere of diameter `width_m` (between
/// the fingers) about its grasp point.
pub fn object_shape(grasp_point: Vector3<f64>, width_m: f64) -> Obstacle {
    Obstacle::fixed(Shape::Sphere {
        center: grasp_point,
        radius: width_m / 2.0,
    })
}

impl World {
    /// The scene's world at `t` (s since the start), every object where the scene puts it.
    pub fn at(scene: &Scene, t: f64) -> Self {
        let tables = scene
            .tables
            .iter()
            .map(|t| {
                Obstacle::fixed(Shape::Box {
                    center: t.center,
                    rotation: t.rotation(),
                    half_extents: t.half_extents,
                })
            })
            .collect();
        let spheres = scene
            .spheres
            .iter()
            .map(|(c, r)| {
                Obstacle::fixed(Shape::Sphere {
                    center: *c,
                    radius: *r,
                })
            })
            .collect();
        let people_xy: Vec<_> = scene.people.iter().map(|p| p.at(t)).collect();
        let people = scene
            .people
            .iter()
            .zip(&people_xy)
            .map(|(p, (xy, v))| person_shapes(p, *xy, *v))
            .collect();
        let objects = scene
            .objects
            .iter()
            .map(|o| object_shape(o.position, o.width_m))
            .collect();
        Self {
            tables,
            spheres,
            people,
            people_xy,
            objects,
        }
    }

    /// Every exact shape: tables, static spheres, people.
    pub fn obstacles(&self) -> impl Iterator<Item = &Obstacle> {
        self.tables
            .iter()
            .chain(&self.spheres)
            .chain(self.people.iter().flatten())
    }

    /// The person obstacle `o_i` of [`Self::obstacles`] is a shape of (its index in
    /// [`Self::people`]), if it is one.
    pub fn person_of(&self, mut o_i: usize) -> Option<usize> {
        o_i = o_i.checked_sub(self.tables.len() + self.spheres.len())?;
        for (person, shapes) in self.people.iter().enumerate() {
            if o_i < shapes.len() {
                return Some(person);
            }
            o_i -= shapes.len();
        }
        None
    }

    /// What obstacle `o_i` of [`Self::obstacles`] is: `table k`, `sphere k`, `person k`.
    pub fn obstacle_name(&self, o_i: usize) -> String {
        let n_t = self.tables.len();
        match self.person_of(o_i) {
            Some(person) => format!("person {person}"),
            None if o_i < n_t => format!("table {o_i}"),
            None => format!("sphere {}", o_i - n_t),
        }
    }

    /// What perception publishes: every shape and the objects lying still, stamped
    /// `stamp`, in the world frame.
    pub fn perception_msg(&self, stamp: builtin::Time) -> ObstacleArray {
        ObstacleArray {
            header: Header::new(stamp, "world"),
            obstacles: self
                .obstacles()
                .chain(&self.objects)
                .map(obstacle_msg)
                .collect(),
        }
    }
}

/// An object's grasp candidate as perception publishes it: the candidate frame (free axis
/// x, approach z) and the object's own approach interval.
pub fn candidate_msg(o: &SceneObject, stamp: builtin::Time) -> GraspCandidate {
    let [x, y, z, w] = o.quat_xyzw();
    GraspCandidate {
        header: Header::new(stamp, "world"),
        object: o.name.clone(),
        pose: Pose {
            position: Point {
                x: o.position.x,
                y: o.position.y,
                z: o.position.z,
            },
            orientation: Quaternion { x, y, z, w },
        },
        free_axis: GraspCandidate::AXIS_X,
        approach_axis: GraspCandidate::AXIS_Z,
        angle_min: o.angle[0],
        angle_max: o.angle[1],
    }
}
