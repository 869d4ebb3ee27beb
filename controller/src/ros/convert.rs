//! Validation and conversion of incoming ROS 2 messages into RT-loop inputs, and of loop
//! telemetry into ROS 2 time. Pure functions (no DDS), so every rejection is unit-tested.
//!
//! ROS time is the system clock (nanoseconds since the Unix epoch); loop time is the RT
//! loop's monotonic clock. A [`TimeMap`] taken at receipt maps one onto the other.
//!
//! Why over 600 lines: its unit tests (one per rejection); the conversions themselves are about 500
//! lines.

use crate::fabrics::{Obstacle, Shape, Touch, MAX_OBSTACLES};
use crate::kinematics::Data;
use crate::proxies::{world_proxies, Proxy};
use crate::rt::input::{
    check_obstacles, check_subgoal, InputLimits, ObstacleSet, Rejection, Subgoal,
};
use crate::rt::sources::Source;
use nalgebra::{Matrix3, Vector3};
use rgf_hal::Time;
use rgf_ros::msgs::{builtin, geometry_msgs, rgf, std_msgs};
use serde::Serialize;

/// How far a stamp may lie in the future (clock skew between laptop and robot), s.
pub const FUTURE_TOLERANCE_S: f64 = 0.1;

/// The world frame's name; empty `frame_id`s are taken as this too.
pub const WORLD_FRAME: &str = "world";

/// ROS time ↔ loop time at one instant.
#[derive(Debug, Clone, Copy)]
pub struct TimeMap {
    /// ROS time now (ns since the epoch).
    pub ros_now_ns: i64,
    /// Loop time now.
    pub loop_now: Time,
}

impl TimeMap {
    /// The map at (ROS now, loop now).
    pub fn new(ros_now_ns: i64, loop_now: Time) -> Self {
        Self {
            ros_now_ns,
            loop_now,
        }
    }

    /// A ROS stamp on the loop clock; `None` before the loop clock's epoch (ancient).
    pub fn to_loop(&self, t: builtin::Time) -> Option<Time> {
        let loop_ns = self.loop_now.as_duration().as_nanos() as i128
            + (t.to_nanos() as i128 - self.ros_now_ns as i128);
        (loop_ns >= 0).then(|| Time::from_nanos(loop_ns.min(u64::MAX as i128) as u64))
    }

    /// A loop time as a ROS stamp.
    pub fn to_ros(&self, t: Time) -> builtin::Time {
        let d = t.as_duration().as_nanos() as i128 - self.loop_now.as_duration().as_nanos() as i128;
        builtin::Time::from_nanos((self.ros_now_ns as i128 + d) as i64)
    }

    /// Seconds from `t` (ROS) to now; negative for stamps in the future.
    pub fn age_s(&self, t: builtin::Time) -> f64 {
        (self.ros_now_ns - t.to_nanos()) as f64 * 1e-9
    }
}

/// Why the bridge dropped a message before it reached the RT loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reject {
    /// One of the loop's own checks.
    Input(Rejection),
    /// Stamped further in the future than [`FUTURE_TOLERANCE_S`].
    Future,
    /// A frame other than the world frame.
    WrongFrame,
    /// More obstacles than the loop holds.
    TooMany,
    /// Array lengths that do not match, unknown obstacle type, bad stamp field.
    Malformed,
}

impl From<Rejection> for Reject {
    fn from(r: Rejection) -> Self {
        Reject::Input(r)
    }
}

/// Counters of what the bridge received, accepted and rejected (by reason).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct Counters {
    /// Subgoal messages received.
    pub subgoals_received: u64,
    /// Subgoals handed to the loop.
    pub subgoals_accepted: u64,
    /// Obstacle arrays received.
    pub obstacles_received: u64,
    /// Obstacle arrays accepted.
    pub obstacles_accepted: u64,
    /// Peer sphere messages received.
    pub peer_spheres_received: u64,
    /// Peer sphere messages accepted.
    pub peer_spheres_accepted: u64,
    /// Obstacle sets handed to the loop.
    pub obstacle_sets_sent: u64,
    /// Gripper commands received.
    pub gripper_commands_received: u64,
    /// Gripper commands handed to the loop.
    pub gripper_commands_accepted: u64,
    /// Rejected: NaN or ±∞.
    pub rejected_non_finite: u64,
    /// Rejected: stale or already expired.
    pub rejected_stale: u64,
    /// Rejected: stamped in the future.
    pub rejected_future: u64,
    /// Rejected: sequence number not increasing.
    pub rejected_out_of_order: u64,
    /// Rejected: outside the workspace box.
    pub rejected_out_of_workspace: u64,
    /// Rejected: quaternion not unit.
    pub rejected_bad_orientation: u64,
    /// Rejected: invalid obstacle.
    pub rejected_bad_obstacle: u64,
    /// Rejected: a gripper value outside [0, 1].
    pub rejected_out_of_range: u64,
    /// Rejected: a subgoal's touch radius outside (0, 0.15] m or its point not finite.
    pub rejected_bad_touch: u64,
    /// Rejected: too many obstacles.
    pub rejected_too_many: u64,
    /// Rejected: wrong frame.
    pub rejected_wrong_frame: u64,
    /// Rejected: malformed.
    pub rejected_malformed: u64,
    /// Dropped: the input queue was full.
    pub queue_full: u64,
}

impl Counters {
    /// Counts one rejection.
    pub fn count(&mut self, r: Reject) {
        let c = match r {
            Reject::Input(Rejection::NonFinite) => &mut self.rejected_non_finite,
            Reject::Input(Rejection::Stale) => &mut self.rejected_stale,
            Reject::Input(Rejection::OutOfOrder) => &mut self.rejected_out_of_order,
            Reject::Input(Rejection::OutOfWorkspace) => &mut self.rejected_out_of_workspace,
            Reject::Input(Rejection::BadOrientation) => &mut self.rejected_bad_orientation,
            Reject::Input(Rejection::BadObstacle) => &mut self.rejected_bad_obstacle,
            Reject::Input(Rejection::OutOfRange) => &mut self.rejected_out_of_range,
            Reject::Input(Rejection::BadTouch) => &mut self.rejected_bad_touch,
            Reject::Future => &mut self.rejected_future,
            Reject::WrongFrame => &mut self.rejected_wrong_frame,
            Reject::TooMany => &mut self.rejected_too_many,
            Reject::Malformed => &mut self.rejected_malformed,
        };
        *c += 1;
    }

    /// All rejections.
    pub fn rejected(&self) -> u64 {
        self.rejected_non_finite
            + self.rejected_stale
            + self.rejected_future
            + self.rejected_out_of_order
            + self.rejected_out_of_workspace
            + self.rejected_bad_orientation
            + self.rejected_bad_obstacle
            + self.rejected_out_of_range
            + self.rejected_bad_touch
            + self.rejected_too_many
            + self.rejected_wrong_frame
            + self.rejected_malformed
    }
}

fn check_frame(frame: &str) -> Result<(), Reject> {
    if frame.is_empty() || frame == WORLD_FRAME || frame == "/world" {
        Ok(())
    } else {
        Err(Reject::WrongFrame)
    }
}

/// The loop time of a stamp, refusing future and malformed stamps; stamps slightly in the
/// future (within the tolerance) are taken as now.
pub(super) fn stamp_to_loop(t: builtin::Time, map: &TimeMap) -> Result<Time, Reject> {
    if !t.is_valid() {
        return Err(Reject::Malformed);
    }
    if map.age_s(t) < -FUTURE_TOLERANCE_S {
        return Err(Reject::Future);
    }
    let l = map.to_loop(t).ok_or(Reject::Input(Rejection::Stale))?;
    Ok(l.min(map.loop_now))
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn pose_finite(p: &geometry_msgs::Pose) -> bool {
    let (a, q) = (p.position, p.orientation);
    finite(&[a.x, a.y, a.z, q.x, q.y, q.z, q.w])
}

/// A subgoal message as a loop [`Subgoal`], with every check of the loop done here first.
pub fn subgoal(
    m: &rgf::Subgoal,
    map: &TimeMap,
    last_seq: Option<u64>,
    lim: &InputLimits,
) -> Result<Subgoal, Reject> {
    if !pose_finite(&m.pose) || !finite(&m.q_final) {
        return Err(Rejection::NonFinite.into());
    }
    check_frame(&m.header.frame_id)?;
    if !m.q_final.is_empty() && !m.joint_names.is_empty() && m.q_final.len() != m.joint_names.len()
    {
        return Err(Reject::Malformed);
    }
    let stamp = stamp_to_loop(m.header.stamp, map)?;
    if !m.valid_until.is_valid() {
        return Err(Reject::Malformed);
    }
    let valid_until = map
        .to_loop(m.valid_until)
        .ok_or(Reject::Input(Rejection::Stale))?;
    let o = m.pose.orientation;
    let s = Subgoal {
        seq: m.seq,
        stamp,
        valid_until,
        position: m.pose.position.into(),
        orientation: m.orientation_constrained.then_some([o.x, o.y, o.z, o.w]),
        // 0: nowhere; anything else is checked (a NaN radius is a bad touch, not none).
        touch: (m.touch_radius != 0.0).then_some(Touch {
            point: m.touch_point.into(),
            radius: m.touch_radius,
        }),
    };
    check_subgoal(&s, map.loop_now, last_seq, lim)?;
    Ok(s)
}

fn v3(v: geometry_msgs::Vector3) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

fn p3(v: geometry_msgs::Point) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

fn rotation(q: geometry_msgs::Quaternion) -> Result<Matrix3<f64>, Reject> {
    let n = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
    if (n - 1.0).abs() > 1e-3 {
        return Err(Rejection::BadOrientation.into());
    }
    Ok(crate::quat::to_rotation([q.x, q.y, q.z, q.w]))
}

/// One `rgf_msgs/Obstacle` as a fabric obstacle.
pub fn obstacle(o: &rgf::Obstacle) -> Result<Obstacle, Reject> {
    let nums = [
        o.pose.position.x,
        o.pose.position.y,
        o.pose.position.z,
        o.pose.orientation.x,
        o.pose.orientation.y,
        o.pose.orientation.z,
        o.pose.orientation.w,
        o.half_extents.x,
        o.half_extents.y,
        o.half_extents.z,
        o.radius,
        o.point_b.x,
        o.point_b.y,
        o.point_b.z,
        o.normal.x,
        o.normal.y,
        o.normal.z,
        o.offset,
        o.velocity.x,
        o.velocity.y,
        o.velocity.z,
        o.acceleration.x,
        o.acceleration.y,
        o.acceleration.z,
    ];
    if !finite(&nums) {
        return Err(Rejection::NonFinite.into());
    }
    let c = p3(o.pose.position);
    let shape = match o.type_ {
        rgf::Obstacle::SPHERE => Shape::Sphere {
            center: c,
            radius: o.radius,
        },
        rgf::Obstacle::BOX => Shape::Box {
            center: c,
            rotation: rotation(o.pose.orientation)?,
            half_extents: v3(o.half_extents),
        },
        rgf::Obstacle::CAPSULE => Shape::Capsule {
            a: c,
            b: p3(o.point_b),
            radius: o.radius,
        },
        rgf::Obstacle::PLANE => Shape::Plane {
            normal: v3(o.normal),
            offset: o.offset,
        },
        _ => return Err(Reject::Malformed),
    };
    let ob = Obstacle {
        shape,
        velocity: v3(o.velocity),
        acceleration: v3(o.acceleration),
    };
    if !ob.is_valid() {
        return Err(Rejection::BadObstacle.into());
    }
    Ok(ob)
}

fn vmsg(v: &Vector3<f64>) -> geometry_msgs::Vector3 {
    geometry_msgs::Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

fn pmsg(v: &Vector3<f64>) -> geometry_msgs::Point {
    geometry_msgs::Point {
        x: v.x,
        y: v.y,
        z: v.z,
    }
}

/// A fabric obstacle as the `rgf_msgs/Obstacle` perception publishes (the inverse of
/// [`obstacle`]: what a world publisher and the simulator send).
pub fn obstacle_msg(o: &Obstacle) -> rgf::Obstacle {
    let mut m = rgf::Obstacle {
        velocity: vmsg(&o.velocity),
        acceleration: vmsg(&o.acceleration),
        ..Default::default()
    };
    match o.shape {
        Shape::Sphere { center, radius } => {
            m.type_ = rgf::Obstacle::SPHERE;
            m.pose.position = pmsg(&center);
            m.radius = radius;
        }
        Shape::Box {
            center,
            rotation,
            half_extents,
        } => {
            let [x, y, z, w] = crate::quat::from_rotation(&rotation);
            m.type_ = rgf::Obstacle::BOX;
            m.pose.position = pmsg(&center);
            m.pose.orientation = geometry_msgs::Quaternion { x, y, z, w };
            m.half_extents = vmsg(&half_extents);
        }
        Shape::Capsule { a, b, radius } => {
            m.type_ = rgf::Obstacle::CAPSULE;
            m.pose.position = pmsg(&a);
            m.point_b = pmsg(&b);
            m.radius = radius;
        }
        Shape::Plane { normal, offset } => {
            m.type_ = rgf::Obstacle::PLANE;
            m.normal = vmsg(&normal);
            m.offset = offset;
        }
    }
    m
}

/// The loop time of a world-frame header no older than `lim.max_age_s` (obstacle and peer
/// snapshots).
fn fresh_world_stamp(
    h: &std_msgs::Header,
    map: &TimeMap,
    lim: &InputLimits,
) -> Result<Time, Reject> {
    check_frame(&h.frame_id)?;
    let stamp = stamp_to_loop(h.stamp, map)?;
    if map.loop_now.secs_since(stamp) > lim.max_age_s {
        return Err(Rejection::Stale.into());
    }
    Ok(stamp)
}

/// An obstacle array: its loop stamp and obstacles.
pub fn obstacles(
    m: &rgf::ObstacleArray,
    map: &TimeMap,
    lim: &InputLimits,
) -> Result<(Time, Vec<Obstacle>), Reject> {
    let stamp = fresh_world_stamp(&m.header, map, lim)?;
    if m.obstacles.len() > MAX_OBSTACLES {
        return Err(Reject::TooMany);
    }
    let v = m
        .obstacles
        .iter()
        .map(obstacle)
        .collect::<Result<Vec<_>, _>>()?;
    Ok((stamp, v))
}

/// Another robot's collision spheres as moving sphere obstacles.
pub fn peer_spheres(
    m: &rgf::CollisionSpheres,
    map: &TimeMap,
    lim: &InputLimits,
) -> Result<(Time, Vec<Obstacle>), Reject> {
    let stamp = fresh_world_stamp(&m.header, map, lim)?;
    let n = m.centers.len();
    if m.radii.len() != n || !(m.velocities.is_empty() || m.velocities.len() == n) {
        return Err(Reject::Malformed);
    }
    if n > MAX_OBSTACLES {
        return Err(Reject::TooMany);
    }
    let mut v = Vec::with_capacity(n);
    for i in 0..n {
        let vel = m.velocities.get(i).copied().unwrap_or_default();
        let ob = Obstacle {
            shape: Shape::Sphere {
                center: p3(m.centers[i]),
                radius: m.radii[i],
            },
            velocity: v3(vel),
            acceleration: Vector3::zeros(),
        };
        if !finite(&[
            m.centers[i].x,
            m.centers[i].y,
            m.centers[i].z,
            m.radii[i],
            vel.x,
            vel.y,
            vel.z,
        ]) {
            return Err(Rejection::NonFinite.into());
        }
        if !ob.is_valid() {
            return Err(Rejection::BadObstacle.into());
        }
        v.push(ob);
    }
    Ok((stamp, v))
}

/// One source's snapshot for the loop: perception's array or one peer's spheres, as
/// converted by [`obstacles`] or [`peer_spheres`]. The loop ages and merges the sources
/// itself, every tick ([`crate::rt::sources`]).
pub fn snapshot(
    source: Source,
    (stamp, obs): &(Time, Vec<Obstacle>),
    map: &TimeMap,
    lim: &InputLimits,
) -> Result<ObstacleSet, Reject> {
    let mut set = ObstacleSet {
        source,
        stamp: *stamp,
        obstacles: heapless::Vec::new(),
    };
    for o in obs {
        set.obstacles.push(*o).map_err(|_| Reject::TooMany)?;
    }
    check_obstacles(&set, map.loop_now, lim)?;
    Ok(set)
}

/// The coarse proxy set a robot publishes for its peers (`collision_spheres`) at the state
/// `kin` holds (positions and velocities), one function for the bridge and the simulator.
pub fn proxies_msg<const N: usize>(
    proxies: &[Proxy],
    kin: &Data<N>,
    robot: &str,
    header: std_msgs::Header,
) -> rgf::CollisionSpheres {
    let mut msg = rgf::CollisionSpheres {
        header,
        robot: robot.into(),
        centers: Vec::with_capacity(proxies.len()),
        radii: Vec::with_capacity(proxies.len()),
        velocities: Vec::with_capacity(proxies.len()),
    };
    for p in world_proxies(proxies, kin) {
        let (c, v) = (p.center, p.velocity);
        msg.centers.push(geometry_msgs::Point {
            x: c.x,
            y: c.y,
            z: c.z,
        });
        msg.radii.push(p.radius);
        msg.velocities.push(geometry_msgs::Vector3 {
            x: v.x,
            y: v.y,
            z: v.z,
        });
    }
    msg
}

#[cfg(test)]
mod tests {
    use super::*;
    use rgf_ros::msgs::std_msgs::Header;

    const NOW_NS: i64 = 1_800_000_000_000_000_000;

    fn map() -> TimeMap {
        TimeMap::new(NOW_NS, Time::from_secs_f64(100.0))
    }

    fn lim() -> InputLimits {
        InputLimits {
            workspace_min: [-10.0, -10.0, 0.0],
            workspace_max: [10.0, 10.0, 1.5],
            max_age_s: 0.5,
        }
    }

    fn at(offset_s: f64) -> builtin::Time {
        builtin::Time::from_nanos(NOW_NS + (offset_s * 1e9) as i64)
    }

    fn good() -> rgf::Subgoal {
        rgf::Subgoal {
            header: Header::new(at(-0.01), "world"),
            seq: 7,
            valid_until: at(0.5),
            pose: geometry_msgs::Pose {
                position: [1.0, 0.4, 0.6].into(),
                orientation: Default::default(),
            },
            orientation_constrained: false,
            joint_names: vec![],
            q_final: vec![],
            touch_point: Default::default(),
            touch_radius: 0.0,
        }
    }

    #[test]
    fn converts_times() {
        let m = map();
        let l = m.to_loop(at(-0.25)).unwrap();
        assert!((l.as_secs_f64() - 99.75).abs() < 1e-9);
        assert_eq!(m.to_ros(l), at(-0.25));
        assert_eq!(m.to_loop(at(-200.0)), None);
    }

    #[test]
    fn accepts_a_good_subgoal() {
        let s = subgoal(&good(), &map(), Some(6), &lim()).unwrap();
        assert_eq!(s.seq, 7);
        assert_eq!(s.position, [1.0, 0.4, 0.6]);
        assert!((s.valid_until.as_secs_f64() - 100.5).abs() < 1e-6);
        assert_eq!(s.orientation, None);
        let mut c = good();
        c.orientation_constrained = true;
        c.pose.orientation = geometry_msgs::Quaternion {
            x: 0.0,
            y: 1.0,
            z: 0.0,
            w: 0.0,
        };
        let s = subgoal(&c, &map(), None, &lim()).unwrap();
        assert_eq!(s.orientation, Some([0.0, 1.0, 0.0, 0.0]));
        assert_eq!(s.touch, None, "touch_radius 0: nowhere");
        c.touch_point = [1.0, 0.4, 0.6].into();
        c.touch_radius = 0.04;
        let s = subgoal(&c, &map(), None, &lim()).unwrap();
        assert_eq!(
            s.touch,
            Some(Touch {
                point: [1.0, 0.4, 0.6],
                radius: 0.04
            })
        );
    }

    #[test]
    fn rejects_each_kind_of_bad_subgoal() {
        let r = |m: rgf::Subgoal, last: Option<u64>| subgoal(&m, &map(), last, &lim()).unwrap_err();
        let mut m = good();
        m.pose.position.y = f64::NAN;
        assert_eq!(r(m, None), Reject::Input(Rejection::NonFinite));
        let mut m = good();
        m.pose.orientation.w = f64::INFINITY;
        assert_eq!(r(m, None), Reject::Input(Rejection::NonFinite));
        assert_eq!(r(good(), Some(7)), Reject::Input(Rejection::OutOfOrder));
        let mut m = good();
        m.header.stamp = at(-2.0);
        assert_eq!(r(m, None), Reject::Input(Rejection::Stale));
        let mut m = good();
        m.valid_until = at(-0.001);
        assert_eq!(r(m, None), Reject::Input(Rejection::Stale));
        let mut m = good();
        m.header.stamp = at(1.0);
        assert_eq!(r(m, None), Reject::Future);
        let mut m = good();
        m.pose.position.z = 3.0;
        assert_eq!(r(m, None), Reject::Input(Rejection::OutOfWorkspace));
        let mut m = good();
        m.orientation_constrained = true;
        m.pose.orientation.x = 1.0;
        assert_eq!(r(m, None), Reject::Input(Rejection::BadOrientation));
        let mut m = good();
        m.header.frame_id = "base_link".into();
        assert_eq!(r(m, None), Reject::WrongFrame);
        for radius in [-0.01, 0.2, f64::NAN] {
            let mut m = good();
            m.touch_radius = radius;
            assert_eq!(r(m, None), Reject::Input(Rejection::BadTouch), "{radius}");
        }
        let mut m = good();
        m.touch_radius = 0.05;
        m.touch_point.x = f64::INFINITY;
        assert_eq!(r(m, None), Reject::Input(Rejection::BadTouch));
        let mut c = Counters::default();
        c.count(Reject::Future);
        c.count(Reject::Input(Rejection::Stale));
        assert_eq!(
            (c.rejected_future, c.rejected_stale, c.rejected()),
            (1, 1, 2)
        );
    }

    #[test]
    fn obstacle_message_round_trips_every_shape() {
        let rot = *nalgebra::Rotation3::from_euler_angles(0.1, -0.2, 0.7).matrix();
        let shapes = [
            Shape::Sphere {
                center: Vector3::new(1.0, 2.0, 0.3),
                radius: 0.2,
            },
            Shape::Box {
                center: Vector3::new(-1.0, 0.5, 0.4),
                rotation: rot,
                half_extents: Vector3::new(0.6, 0.4, 0.37),
            },
            Shape::Capsule {
                a: Vector3::new(0.0, 1.0, 0.2),
                b: Vector3::new(0.1, 1.0, 1.6),
                radius: 0.22,
            },
            Shape::Plane {
                normal: Vector3::new(0.0, -1.0, 0.0),
                offset: 3.0,
            },
        ];
        for shape in shapes {
            let o = Obstacle {
                shape,
                velocity: Vector3::new(0.3, -0.1, 0.0),
                acceleration: Vector3::new(0.0, 0.0, 0.01),
            };
            let back = obstacle(&obstacle_msg(&o)).unwrap();
            // Compare by the distance each gives to probe points (independent of the
            // representation), and the motion exactly.
            for p in [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [-0.7, 0.6, 0.5]] {
                let p = Vector3::from(p);
                let (a, b) = (o.shape.distance(&p), back.shape.distance(&p));
                assert!((a.core - a.core_radius - (b.core - b.core_radius)).abs() < 1e-9);
            }
            assert_eq!(
                (o.velocity, o.acceleration),
                (back.velocity, back.acceleration)
            );
        }
    }

    #[test]
    fn converts_and_checks_obstacles() {
        let sphere = rgf::Obstacle {
            type_: rgf::Obstacle::SPHERE,
            pose: geometry_msgs::Pose {
                position: [2.0, 0.0, 0.5].into(),
                orientation: Default::default(),
            },
            radius: 0.2,
            velocity: [0.1, 0.0, 0.0].into(),
            ..Default::default()
        };
        let table = rgf::Obstacle {
            type_: rgf::Obstacle::BOX,
            pose: geometry_msgs::Pose::default(),
            half_extents: [0.5, 0.4, 0.35].into(),
            ..Default::default()
        };
        let arr = rgf::ObstacleArray {
            header: Header::new(at(-0.05), ""),
            obstacles: vec![sphere.clone(), table],
        };
        let (_, v) = obstacles(&arr, &map(), &lim()).unwrap();
        assert_eq!(v.len(), 2);
        let mut bad = arr.clone();
        bad.obstacles[0].radius = -1.0;
        assert_eq!(
            obstacles(&bad, &map(), &lim()).unwrap_err(),
            Reject::Input(Rejection::BadObstacle)
        );
        let mut bad = arr.clone();
        bad.obstacles[1].pose.orientation.w = 2.0;
        assert_eq!(
            obstacles(&bad, &map(), &lim()).unwrap_err(),
            Reject::Input(Rejection::BadOrientation)
        );
        let mut bad = arr.clone();
        bad.obstacles[0].type_ = 9;
        assert_eq!(
            obstacles(&bad, &map(), &lim()).unwrap_err(),
            Reject::Malformed
        );
        let mut bad = arr.clone();
        bad.obstacles = vec![sphere; MAX_OBSTACLES + 1];
        assert_eq!(
            obstacles(&bad, &map(), &lim()).unwrap_err(),
            Reject::TooMany
        );
        let mut old = arr.clone();
        old.header.stamp = at(-1.0);
        assert_eq!(
            obstacles(&old, &map(), &lim()).unwrap_err(),
            Reject::Input(Rejection::Stale)
        );

        let peer = rgf::CollisionSpheres {
            header: Header::new(at(-0.02), "world"),
            robot: "robot2".into(),
            centers: vec![[3.0, 0.0, 0.3].into()],
            radii: vec![0.4],
            velocities: vec![],
        };
        let p = peer_spheres(&peer, &map(), &lim()).unwrap();
        let mut badp = peer.clone();
        badp.radii.push(1.0);
        assert_eq!(
            peer_spheres(&badp, &map(), &lim()).unwrap_err(),
            Reject::Malformed
        );
        // Snapshots: each source on its own, stamped with its message; a stale one refused.
        let a = obstacles(&arr, &map(), &lim()).unwrap();
        let set = snapshot(Source::Perception, &a, &map(), &lim()).unwrap();
        assert_eq!((set.obstacles.len(), set.stamp), (2, a.0));
        let set = snapshot(Source::Peer(1), &p, &map(), &lim()).unwrap();
        assert_eq!((set.source, set.obstacles.len()), (Source::Peer(1), 1));
        let stale = (Time::from_secs_f64(10.0), v.clone());
        assert_eq!(
            snapshot(Source::Perception, &stale, &map(), &lim()).unwrap_err(),
            Reject::Input(Rejection::Stale)
        );
    }
}
