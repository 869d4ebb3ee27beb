//! The hardware side of the controller's ROS 2 thread (`--hal dingo-kinova`): the non-RT
//! ends of the arm and base drivers' lock-free queues, wired to ROS 2 topics named in
//! `hal.toml`.
//!
//! * Arm (ros2_kortex): `kinova.joint_state_topic` (`sensor_msgs/JointState`) in; each
//!   message is mapped by joint name onto joint_1..joint_6 (`kinova.joint_prefix` + the
//!   model's arm joint names; other joints such as the gripper's are ignored), refused when
//!   an arm joint is missing, duplicated or non-finite, stamped with the loop clock on
//!   receipt and pushed into [`KinovaLink`]. The driver's commands are published as
//!   `trajectory_msgs/JointTrajectory` on `kinova.trajectory_topic` (header stamp 0: the
//!   joint_trajectory_controller starts it on receipt) or, with `command_mode = "velocity"`,
//!   as `std_msgs/Float64MultiArray` on `kinova.velocity_topic`.
//! * Base (`base.driver = "cmd_vel"`, Clearpath's stack): `geometry_msgs/Twist` out on
//!   `base.cmd_vel_topic`, `nav_msgs/Odometry` in from `base.odom_topic` (yaw unwrapped to
//!   a continuous angle, twist in the body frame), pushed into [`CmdVelLink`].
//! * Gripper (`gripper.driver = "kortex"`): ros2_kortex's `GripperCommand` action and the
//!   finger joint, through [`crate::gripper::GripperBridge`].
//!
//! Only the newest valid joint state / odometry of each pass is handed over (the bridge
//! passes every ≤ 4 ms, so at most ~10 per 25 Hz tick reach the RT side's 31-slot queue).
//! Everything here allocates freely: it is never called from the RT thread.

use super::msgs::geometry_msgs::{Twist, Vector3};
use super::msgs::nav_msgs::Odometry;
use super::msgs::sensor_msgs::JointState;
use super::msgs::std_msgs::{Float64MultiArray, Header};
use super::msgs::trajectory_msgs::{JointTrajectory, JointTrajectoryPoint};
use super::msgs::{builtin, geometry_msgs};
use super::node::{qos, Publisher, RosNode, Subscription};
use rgf_hal::cmd_vel::{CmdVelLink, OdomMsg, TwistMsg};
use rgf_hal::config::HalConfig;
use rgf_hal::kinova::{ArmCommandMsg, JointStateMsg, KinovaLink, Trajectory};
use rgf_hal::{BodyTwist, Time, ARM_DOF};
use serde::Serialize;

/// The arm's non-RT end and its topics.
#[derive(Debug)]
pub struct ArmSide {
    /// The Kinova driver's queues.
    pub link: KinovaLink,
    /// ROS 2 names of joint_1..joint_6 (prefix + model names), in the driver's order.
    pub joint_names: [String; ARM_DOF],
    /// `sensor_msgs/JointState` in.
    pub joint_state_topic: String,
    /// `trajectory_msgs/JointTrajectory` out.
    pub trajectory_topic: String,
    /// `std_msgs/Float64MultiArray` out (velocity mode).
    pub velocity_topic: String,
}

impl ArmSide {
    /// From hal.toml `[kinova]` and the model's arm joint names (DoF 3..9).
    pub fn from_config(link: KinovaLink, hal: &HalConfig, arm_names: &[String; ARM_DOF]) -> Self {
        let k = &hal.kinova;
        Self {
            link,
            joint_names: core::array::from_fn(|i| format!("{}{}", k.joint_prefix, arm_names[i])),
            joint_state_topic: k.joint_state_topic.clone(),
            trajectory_topic: k.trajectory_topic.clone(),
            velocity_topic: k.velocity_topic.clone(),
        }
    }
}

/// The cmd_vel base's non-RT end and its topics.
#[derive(Debug)]
pub struct BaseSide {
    /// The cmd_vel driver's queues.
    pub link: CmdVelLink,
    /// `geometry_msgs/Twist` out.
    pub cmd_vel_topic: String,
    /// `nav_msgs/Odometry` in.
    pub odom_topic: String,
}

impl BaseSide {
    /// From hal.toml `[base]`.
    pub fn from_config(link: CmdVelLink, hal: &HalConfig) -> Self {
        Self {
            link,
            cmd_vel_topic: hal.base.cmd_vel_topic.clone(),
            odom_topic: hal.base.odom_topic.clone(),
        }
    }
}

/// The drivers the ROS 2 thread serves (none with the mock HAL).
#[derive(Debug, Default)]
pub struct Hardware {
    /// The arm, through ros2_kortex.
    pub arm: Option<ArmSide>,
    /// The base, through Clearpath's cmd_vel (None: the base is on CAN, or the mock).
    pub base: Option<BaseSide>,
    /// The gripper, through ros2_kortex (None: simulated, or the mock).
    pub gripper: Option<crate::gripper::GripperSide>,
}

/// What the hardware side received, refused and published.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize)]
pub struct HwCounters {
    /// Joint-state messages received.
    pub joint_states_received: u64,
    /// Joint states handed to the arm driver.
    pub joint_states_accepted: u64,
    /// Refused: an arm joint's position or velocity was NaN or ±∞.
    pub joint_states_rejected_non_finite: u64,
    /// Refused: an arm joint was missing.
    pub joint_states_rejected_missing_joint: u64,
    /// Refused: array lengths differ from the names, or an arm joint appears twice.
    pub joint_states_rejected_malformed: u64,
    /// Dropped: the arm driver's queue was full.
    pub joint_states_dropped: u64,
    /// Trajectory / velocity commands published.
    pub arm_commands_published: u64,
    /// Odometry messages received.
    pub odometry_received: u64,
    /// Odometry handed to the base driver.
    pub odometry_accepted: u64,
    /// Refused: NaN or ±∞, or a zero quaternion.
    pub odometry_rejected: u64,
    /// Dropped: the base driver's queue was full.
    pub odometry_dropped: u64,
    /// Twists published.
    pub twists_published: u64,
    /// Publish errors.
    pub publish_errors: u64,
    /// The gripper's action client (`gripper.driver = "kortex"`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gripper: Option<crate::gripper::GripperCounters>,
}

/// Why a joint state was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointStateReject {
    /// NaN or ±∞ in an arm joint.
    NonFinite,
    /// An arm joint is not in the message.
    MissingJoint,
    /// Lengths differ, or an arm joint is named twice.
    Malformed,
}

/// The arm joints' (positions, velocities) of a `JointState`, in `names` order. Unknown
/// names are ignored; velocities are required (the fabric needs them).
pub fn joint_state(
    m: &JointState,
    names: &[String; ARM_DOF],
) -> Result<([f64; ARM_DOF], [f64; ARM_DOF]), JointStateReject> {
    if m.position.len() != m.name.len() || m.velocity.len() != m.name.len() {
        return Err(JointStateReject::Malformed);
    }
    let mut found = [None::<usize>; ARM_DOF];
    for (k, n) in m.name.iter().enumerate() {
        if let Some(j) = names.iter().position(|a| a == n) {
            if found[j].is_some() {
                return Err(JointStateReject::Malformed);
            }
            found[j] = Some(k);
        }
    }
    let mut q = [0.0; ARM_DOF];
    let mut qd = [0.0; ARM_DOF];
    for j in 0..ARM_DOF {
        let k = found[j].ok_or(JointStateReject::MissingJoint)?;
        q[j] = m.position[k];
        qd[j] = m.velocity[k];
        if !q[j].is_finite() || !qd[j].is_finite() {
            return Err(JointStateReject::NonFinite);
        }
    }
    Ok((q, qd))
}

/// Makes a wrapped yaw (−π..π, from a quaternion) continuous, as the base joint needs.
#[derive(Debug, Clone, Copy, Default)]
pub struct YawUnwrap {
    last: Option<(f64, f64)>,
}

impl YawUnwrap {
    /// The continuous yaw for the wrapped `yaw`.
    pub fn unwrap(&mut self, yaw: f64) -> f64 {
        let c = match self.last {
            None => yaw,
            Some((raw, cont)) => {
                let d = yaw - raw;
                cont + d.sin().atan2(d.cos())
            }
        };
        self.last = Some((yaw, c));
        c
    }
}

/// The planar part of an odometry message: (`[x, y, continuous yaw]`, body twist).
pub fn odometry(m: &Odometry, yaw: &mut YawUnwrap) -> Option<([f64; 3], BodyTwist)> {
    let p = &m.pose.pose;
    let (o, t) = (p.orientation, m.twist.twist);
    let v = [
        p.position.x,
        p.position.y,
        o.x,
        o.y,
        o.z,
        o.w,
        t.linear.x,
        t.linear.y,
        t.angular.z,
    ];
    let n2 = o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w;
    // n2 finite too: components of 1e200 are finite but their squares are not (NaN yaw).
    if !v.iter().all(|x| x.is_finite()) || !n2.is_finite() || n2 < 1e-6 {
        return None;
    }
    let psi = (2.0 * (o.w * o.z + o.x * o.y)).atan2(n2 - 2.0 * (o.y * o.y + o.z * o.z));
    if !psi.is_finite() {
        return None;
    }
    Some((
        [p.position.x, p.position.y, yaw.unwrap(psi)],
        BodyTwist {
            vx: t.linear.x,
            vy: t.linear.y,
            wz: t.angular.z,
        },
    ))
}

/// The driver's trajectory as a `JointTrajectory` for joint_trajectory_controller.
pub fn trajectory_msg(t: &Trajectory, names: &[String; ARM_DOF]) -> JointTrajectory {
    JointTrajectory {
        // Stamp 0: the controller starts the trajectory when it receives it.
        header: Header::default(),
        joint_names: names.to_vec(),
        points: t
            .points
            .iter()
            .map(|p| JointTrajectoryPoint {
                positions: p.positions.to_vec(),
                velocities: p.velocities.to_vec(),
                accelerations: vec![],
                effort: vec![],
                time_from_start: builtin::Duration {
                    sec: p.time_from_start.as_secs() as i32,
                    nanosec: p.time_from_start.subsec_nanos(),
                },
            })
            .collect(),
    }
}

/// A body twist as a `geometry_msgs/Twist`.
pub fn twist_msg(t: &TwistMsg) -> Twist {
    Twist {
        linear: Vector3 {
            x: t.twist.vx,
            y: t.twist.vy,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: t.twist.wz,
        },
    }
}

struct ArmIo {
    side: ArmSide,
    states: Subscription<JointState>,
    traj_pub: Publisher<JointTrajectory>,
    vel_pub: Publisher<Float64MultiArray>,
}

struct BaseIo {
    side: BaseSide,
    odom: Subscription<Odometry>,
    twist_pub: Publisher<Twist>,
    yaw: YawUnwrap,
}

/// The topics of [`Hardware`] on the bridge's node (the controller's bridge thread spins it).
pub struct HwBridge {
    arm: Option<ArmIo>,
    base: Option<BaseIo>,
    gripper: Option<crate::gripper::GripperBridge>,
    counters: HwCounters,
}

impl std::fmt::Debug for HwBridge {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HwBridge")
            .field("arm", &self.arm.is_some())
            .field("base", &self.base.is_some())
            .field("gripper", &self.gripper)
            .field("counters", &self.counters)
            .finish()
    }
}

impl HwBridge {
    /// Subscribes and advertises the drivers' topics on `node`.
    pub fn new(node: &mut RosNode, hw: Hardware) -> Result<Self, String> {
        let arm = match hw.arm {
            None => None,
            Some(side) => Some(ArmIo {
                states: node.subscription(&side.joint_state_topic, qos::sensor(10))?,
                traj_pub: node.publisher(&side.trajectory_topic, qos::reliable(10))?,
                vel_pub: node.publisher(&side.velocity_topic, qos::reliable(10))?,
                side,
            }),
        };
        let base = match hw.base {
            None => None,
            Some(side) => Some(BaseIo {
                odom: node.subscription(&side.odom_topic, qos::sensor(10))?,
                twist_pub: node.publisher(&side.cmd_vel_topic, qos::reliable(10))?,
                side,
                yaw: YawUnwrap::default(),
            }),
        };
        let gripper = match hw.gripper {
            None => None,
            Some(side) => Some(crate::gripper::GripperBridge::new(node, side)?),
        };
        Ok(Self {
            arm,
            base,
            gripper,
            counters: HwCounters::default(),
        })
    }

    /// Whether there is anything to serve.
    pub fn is_empty(&self) -> bool {
        self.arm.is_none() && self.base.is_none() && self.gripper.is_none()
    }

    /// What the drivers' topics have seen so far.
    pub fn counters(&self) -> HwCounters {
        let mut c = self.counters.clone();
        c.gripper = self.gripper.as_ref().map(|g| g.counters());
        c
    }

    /// One pass: hand the newest state over, publish every pending command (`node`: the
    /// node the topics are on, for the gripper's action client).
    pub fn spin(&mut self, node: &RosNode, loop_now: &dyn Fn() -> Time) {
        if let Some(g) = &mut self.gripper {
            g.spin(node, loop_now);
        }
        let c = &mut self.counters;
        if let Some(a) = &mut self.arm {
            let mut newest = None;
            while let Ok(Some((m, _))) = a.states.take() {
                c.joint_states_received += 1;
                match joint_state(&m, &a.side.joint_names) {
                    Ok(s) => newest = Some(s),
                    Err(JointStateReject::NonFinite) => c.joint_states_rejected_non_finite += 1,
                    Err(JointStateReject::MissingJoint) => {
                        c.joint_states_rejected_missing_joint += 1
                    }
                    Err(JointStateReject::Malformed) => c.joint_states_rejected_malformed += 1,
                }
            }
            if let Some((positions, velocities)) = newest {
                let s = JointStateMsg {
                    stamp: loop_now(),
                    positions,
                    velocities,
                };
                if a.side.link.push_joint_state(s) {
                    c.joint_states_accepted += 1;
                } else {
                    c.joint_states_dropped += 1;
                }
            }
            while let Some(cmd) = a.side.link.pop_command() {
                let r = match cmd {
                    ArmCommandMsg::Trajectory(t) => a
                        .traj_pub
                        .publish(trajectory_msg(&t, &a.side.joint_names))
                        .map_err(|_| ()),
                    ArmCommandMsg::Velocity { velocities, .. } => a
                        .vel_pub
                        .publish(Float64MultiArray {
                            layout: Default::default(),
                            data: velocities.to_vec(),
                        })
                        .map_err(|_| ()),
                };
                match r {
                    Ok(()) => c.arm_commands_published += 1,
                    Err(_) => c.publish_errors += 1,
                }
            }
        }
        if let Some(b) = &mut self.base {
            let mut newest = None;
            while let Ok(Some((m, _))) = b.odom.take() {
                c.odometry_received += 1;
                match odometry(&m, &mut b.yaw) {
                    Some(o) => newest = Some(o),
                    None => c.odometry_rejected += 1,
                }
            }
            if let Some((pose, twist)) = newest {
                let o = OdomMsg {
                    stamp: loop_now(),
                    pose,
                    twist,
                };
                if b.side.link.push_odom(o) {
                    c.odometry_accepted += 1;
                } else {
                    c.odometry_dropped += 1;
                }
            }
            while let Some(t) = b.side.link.pop_twist() {
                match b.twist_pub.publish(twist_msg(&t)) {
                    Ok(()) => c.twists_published += 1,
                    Err(_) => c.publish_errors += 1,
                }
            }
        }
    }
}

/// A quaternion for a yaw (the test peers and the tests use it).
pub fn yaw_quaternion(yaw: f64) -> geometry_msgs::Quaternion {
    let (s, c) = (0.5 * yaw).sin_cos();
    geometry_msgs::Quaternion {
        x: 0.0,
        y: 0.0,
        z: s,
        w: c,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rgf_hal::kinova::TrajectoryPoint;

    fn names() -> [String; ARM_DOF] {
        core::array::from_fn(|i| format!("joint_{}", i + 1))
    }

    fn js(name: &[&str], position: &[f64], velocity: &[f64]) -> JointState {
        JointState {
            name: name.iter().map(|s| s.to_string()).collect(),
            position: position.to_vec(),
            velocity: velocity.to_vec(),
            ..Default::default()
        }
    }

    #[test]
    fn joint_states_map_by_name_and_ignore_other_joints() {
        // ros2_kortex order is not guaranteed; the gripper joint is not ours.
        let m = js(
            &[
                "joint_3",
                "right_finger_bottom_joint",
                "joint_1",
                "joint_2",
                "joint_6",
                "joint_5",
                "joint_4",
            ],
            &[3.0, f64::NAN, 1.0, 2.0, 6.0, 5.0, 4.0],
            &[0.3, 9.0, 0.1, 0.2, 0.6, 0.5, 0.4],
        );
        let (q, qd) = joint_state(&m, &names()).unwrap();
        assert_eq!(q, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!(qd, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
    }

    #[test]
    fn bad_joint_states_are_refused() {
        let n = [
            "joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6",
        ];
        let ok = [0.0; 6];
        let mut nan = ok;
        nan[4] = f64::NAN;
        assert_eq!(
            joint_state(&js(&n, &nan, &ok), &names()),
            Err(JointStateReject::NonFinite)
        );
        let mut inf = ok;
        inf[0] = f64::INFINITY;
        assert_eq!(
            joint_state(&js(&n, &ok, &inf), &names()),
            Err(JointStateReject::NonFinite)
        );
        assert_eq!(
            joint_state(&js(&n[..5], &ok[..5], &ok[..5]), &names()),
            Err(JointStateReject::MissingJoint)
        );
        assert_eq!(
            joint_state(&js(&n, &ok, &[]), &names()),
            Err(JointStateReject::Malformed)
        );
        assert_eq!(
            joint_state(&js(&n, &ok[..5], &ok), &names()),
            Err(JointStateReject::Malformed)
        );
        let dup = [
            "joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6", "joint_1",
        ];
        assert_eq!(
            joint_state(&js(&dup, &[0.0; 7], &[0.0; 7]), &names()),
            Err(JointStateReject::Malformed)
        );
        // A prefix (ros2_kortex `prefix:=left_`) must match exactly.
        let pre: [String; 6] = core::array::from_fn(|i| format!("left_joint_{}", i + 1));
        assert_eq!(
            joint_state(&js(&n, &ok, &ok), &pre),
            Err(JointStateReject::MissingJoint)
        );
    }

    #[test]
    fn odometry_yaw_is_continuous_and_twist_is_body_frame() {
        let mut u = YawUnwrap::default();
        let mut m = Odometry::default();
        let mut last = 0.0;
        // Turn through +π several times: the continuous yaw keeps growing.
        for k in 0..200 {
            let yaw = 0.05 * k as f64;
            m.pose.pose.orientation = yaw_quaternion(yaw);
            m.pose.pose.position.x = k as f64;
            m.twist.twist.linear.y = 0.5;
            m.twist.twist.angular.z = 1.25;
            let (p, t) = odometry(&m, &mut u).unwrap();
            assert!((p[2] - yaw).abs() < 1e-9, "{k}: {} vs {yaw}", p[2]);
            assert_eq!(p[0], k as f64);
            assert_eq!((t.vx, t.vy, t.wz), (0.0, 0.5, 1.25));
            last = p[2];
        }
        assert!(last > 9.0);
        m.pose.pose.orientation = geometry_msgs::Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        assert!(odometry(&m, &mut u).is_none());
        m.pose.pose.orientation = yaw_quaternion(0.0);
        m.twist.twist.linear.x = f64::NAN;
        assert!(odometry(&m, &mut u).is_none());
        // Found by fuzzing: finite components whose squares are not gave a NaN yaw.
        m.twist.twist.linear.x = 0.0;
        m.pose.pose.orientation = geometry_msgs::Quaternion {
            x: 1e200,
            y: 0.0,
            z: 1e200,
            w: 1.0,
        };
        assert!(odometry(&m, &mut u).is_none());
    }

    #[test]
    fn trajectories_keep_names_points_and_times() {
        let mut t = Trajectory::default();
        for i in 1..=3 {
            let _ = t.points.push(TrajectoryPoint {
                positions: [0.1 * i as f64; 6],
                velocities: [0.5; 6],
                time_from_start: std::time::Duration::from_millis(40 * i),
            });
        }
        let m = trajectory_msg(&t, &names());
        assert_eq!(m.joint_names[5], "joint_6");
        assert_eq!(m.header.stamp, builtin::Time::default());
        assert_eq!(m.points.len(), 3);
        assert_eq!(m.points[2].positions, t.points[2].positions.to_vec());
        assert_eq!(m.points[2].velocities, vec![0.5; 6]);
        assert_eq!(
            (
                m.points[2].time_from_start.sec,
                m.points[2].time_from_start.nanosec
            ),
            (0, 120_000_000)
        );
        let tw = twist_msg(&TwistMsg {
            stamp: Time::ZERO,
            twist: BodyTwist {
                vx: 0.1,
                vy: -0.2,
                wz: 0.3,
            },
        });
        assert_eq!((tw.linear.x, tw.linear.y, tw.angular.z), (0.1, -0.2, 0.3));
    }
}
