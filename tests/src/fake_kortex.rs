//! A fake ros2_kortex arm and Clearpath base, the robot's side of `rgf-controller --hal
//! dingo-kinova` over real DDS (RustDDS via ros2-client).
//!
//! [`FakeKortex`] stands in for three things on the robot:
//!
//! - **ros2_kortex's Gen3 Lite driver**: it publishes `sensor_msgs/JointState` with the six
//!   arm joints in kortex's own order (not the model's), their velocities, then the
//!   gripper's finger joint (hal.toml `gripper.joint`, read by the controller's gripper
//!   driver; [`FakeKortex::finger_rad`], open by default) and a joint nobody reads,
//!   `left_finger_bottom_joint`, NaN (the arm and the gripper must ignore it);
//! - **joint_trajectory_controller**: it takes `trajectory_msgs/JointTrajectory` and follows
//!   it exactly (linear between points, held after the last); a new trajectory starts from
//!   the current desired state;
//! - **the Clearpath base**: it integrates `geometry_msgs/Twist` (body frame) into its pose,
//!   stops when no `cmd_vel` came for 0.5 s (twist_mux), and publishes `nav_msgs/Odometry`
//!   every second step.
//!
//! It also stands in for perception: an empty `rgf_msgs/ObstacleArray` on `obstacles` every
//! step (the controller holds without one), unless [`FakeKortex::publish_world`] is cleared.
//!
//! Topics and joint names are read from the deploy config the controller loads. Everything
//! runs on the caller's thread: [`FakeKortex::step`], every ~10 ms, takes what arrived,
//! integrates and publishes (the node's own ros2-client spinner thread aside, as every
//! [`RosNode`] has).

use crate::ScratchDeploy;
use rgf_controller::app::{arm_joint_names, Setup};
use rgf_ros::hw::yaw_quaternion;
use rgf_ros::msgs::builtin;
use rgf_ros::msgs::geometry_msgs::Twist;
use rgf_ros::msgs::nav_msgs::Odometry;
use rgf_ros::msgs::rgf::ObstacleArray;
use rgf_ros::msgs::sensor_msgs::JointState;
use rgf_ros::msgs::std_msgs::Header;
use rgf_ros::msgs::trajectory_msgs::JointTrajectory;
use rgf_ros::node::{qos, Publisher, RosNode, Subscription};
use std::time::{Duration, Instant};

/// ros2_kortex's order of the arm joints in `/joint_states`, as model joint indices.
const KORTEX_ORDER: [usize; 6] = [2, 0, 1, 5, 3, 4];
/// twist_mux: the base stops after this long without a `cmd_vel`.
const TWIST_TIMEOUT: Duration = Duration::from_millis(500);
/// The longest step integrated at once, s (a late step does not jump).
const MAX_DT_S: f64 = 0.05;

/// A private copy of `deploy/dinova/` with `[base] driver = "cmd_vel"`: the configuration
/// in which the controller talks to Clearpath's stack (and so to [`FakeKortex`]'s base)
/// instead of the Pumas over CAN. `name` makes the directory unique.
pub fn cmd_vel_deploy(name: &str) -> ScratchDeploy {
    let d = ScratchDeploy::new(name);
    d.edit("hal.toml", "driver = \"can\"", "driver = \"cmd_vel\"");
    d
}

/// The trajectory joint_trajectory_controller is following.
#[derive(Debug)]
struct Active {
    start: Instant,
    q0: [f64; 6],
    /// (time from start s, positions, velocities) of each point.
    points: Vec<(f64, [f64; 6], [f64; 6])>,
}

impl Active {
    /// From a received trajectory, starting at `q0` now; panics on a point without six
    /// positions and velocities.
    fn new(t: &JointTrajectory, start: Instant, q0: [f64; 6]) -> Self {
        let points = t
            .points
            .iter()
            .map(|p| {
                let q: [f64; 6] = p.positions.as_slice().try_into().expect("6 positions");
                let v: [f64; 6] = p.velocities.as_slice().try_into().expect("6 velocities");
                let tt = p.time_from_start.sec as f64 + p.time_from_start.nanosec as f64 * 1e-9;
                (tt, q, v)
            })
            .collect();
        Self { start, q0, points }
    }

    /// Desired (position, velocity) at `t`: linear between points, held after the last.
    fn sample(&self, t: Instant) -> ([f64; 6], [f64; 6]) {
        let ts = t.saturating_duration_since(self.start).as_secs_f64();
        let (mut pt, mut pq) = (0.0, self.q0);
        for (tt, q, v) in &self.points {
            if ts <= *tt {
                let a = if *tt > pt { (ts - pt) / (tt - pt) } else { 1.0 };
                return (core::array::from_fn(|j| pq[j] + a * (q[j] - pq[j])), *v);
            }
            (pt, pq) = (*tt, *q);
        }
        (pq, [0.0; 6])
    }
}

/// The fake ros2_kortex arm + Clearpath base (+ an empty perception), node
/// `/robot1/fake_kortex`. See the module docs.
pub struct FakeKortex {
    _node: RosNode,
    names: [String; 6],
    finger: String,
    js_pub: Publisher<JointState>,
    odom_pub: Publisher<Odometry>,
    traj_sub: Subscription<JointTrajectory>,
    twist_sub: Subscription<Twist>,
    perception: Publisher<ObstacleArray>,
    active: Option<Active>,
    twist: (Instant, [f64; 3]),
    last: Instant,
    ticks: u64,
    /// Arm joint positions, rad, in the model's order (joint_1..joint_6); starts at the mock
    /// HAL's `initial_positions`.
    pub q: [f64; 6],
    /// Arm joint velocities, rad/s, model order: the followed trajectory's.
    pub qd: [f64; 6],
    /// Base odometry pose (x m, y m, yaw rad), from (0, 0, 0).
    pub base: [f64; 3],
    /// The finger joint's position it reports, rad (0 = open). Set it from
    /// [`crate::fake_gripper::FakeGripperController::finger_rad`] before each step to report
    /// that gripper's fingers in the same `/joint_states` message as the arm.
    pub finger_rad: f64,
    /// Publish joint states each step (clear it to make the arm driver go silent; odometry
    /// continues).
    pub publish_states: bool,
    /// Publish the empty world on `obstacles` each step.
    pub publish_world: bool,
    /// Trajectories received.
    pub trajectories: u64,
    /// Twists received.
    pub twists: u64,
    /// Largest |component| of any twist received (m/s or rad/s).
    pub max_twist: f64,
    /// The last trajectory received.
    pub last_traj: Option<JointTrajectory>,
    /// Publications DDS refused (joint states, odometry, the world).
    pub publish_errors: u64,
}

impl std::fmt::Debug for FakeKortex {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FakeKortex")
            .field("q", &self.q)
            .field("qd", &self.qd)
            .field("base", &self.base)
            .field("finger_rad", &self.finger_rad)
            .field("trajectories", &self.trajectories)
            .field("twists", &self.twists)
            .finish_non_exhaustive()
    }
}

impl FakeKortex {
    /// The fake on DDS `domain` (loopback only: sets `RGF_DDS_NETWORKS=127.0.0.1`), with
    /// the topics and names of `setup`'s hal.toml and robot model; panics when the node or
    /// an endpoint cannot be made.
    pub fn new(domain: u16, setup: &Setup) -> Self {
        std::env::set_var("RGF_DDS_NETWORKS", "127.0.0.1");
        let (k, b) = (&setup.hal.kinova, &setup.hal.base);
        let mut node = RosNode::new("robot1", "fake_kortex", domain).expect("peer node");
        let model_names = arm_joint_names(&setup.model);
        let now = Instant::now();
        Self {
            names: core::array::from_fn(|i| format!("{}{}", k.joint_prefix, model_names[i])),
            finger: format!("{}{}", k.joint_prefix, setup.hal.gripper.joint),
            js_pub: node
                .publisher(&k.joint_state_topic, qos::reliable(10))
                .expect("joint state publisher"),
            odom_pub: node
                .publisher(&b.odom_topic, qos::reliable(10))
                .expect("odometry publisher"),
            traj_sub: node
                .subscription(&k.trajectory_topic, qos::reliable(10))
                .expect("trajectory subscription"),
            twist_sub: node
                .subscription(&b.cmd_vel_topic, qos::reliable(10))
                .expect("cmd_vel subscription"),
            perception: node
                .publisher("obstacles", qos::sensor(1))
                .expect("obstacles publisher"),
            _node: node,
            active: None,
            twist: (now, [0.0; 3]),
            last: now,
            ticks: 0,
            q: setup.hal.mock.arm.initial_positions,
            qd: [0.0; 6],
            base: [0.0; 3],
            finger_rad: 0.0,
            publish_states: true,
            publish_world: true,
            trajectories: 0,
            twists: 0,
            max_twist: 0.0,
            last_traj: None,
            publish_errors: 0,
        }
    }

    /// The 9-DoF state (base odometry pose, arm joints).
    pub fn q9(&self) -> [f64; 9] {
        let mut q = [0.0; 9];
        q[..3].copy_from_slice(&self.base);
        q[3..].copy_from_slice(&self.q);
        q
    }

    /// The joint state ros2_kortex would publish with the arm at `position` (model order):
    /// the arm joints in kortex order with [`Self::qd`], the finger at [`Self::finger_rad`],
    /// the NaN joint.
    pub fn joint_state(&self, position: [f64; 6]) -> JointState {
        let mut m = JointState {
            header: Header::new(builtin::Time::now(), ""),
            ..Default::default()
        };
        let arm = KORTEX_ORDER
            .iter()
            .map(|&j| (self.names[j].as_str(), position[j], self.qd[j]));
        let rest = [
            (self.finger.as_str(), self.finger_rad, 0.0),
            ("left_finger_bottom_joint", f64::NAN, 0.0),
        ];
        for (name, p, v) in arm.chain(rest) {
            m.name.push(name.into());
            m.position.push(p);
            m.velocity.push(v);
            m.effort.push(0.0);
        }
        m
    }

    /// Publishes `m` on the joint-state topic (e.g. a broken [`Self::joint_state`]).
    pub fn publish_joint_state(&mut self, m: JointState) {
        self.publish_errors += u64::from(self.js_pub.publish(m).is_err());
    }

    /// Takes what arrived, integrates the time since the last step (at most 50 ms) of arm
    /// and base, publishes the world, the joint state (if [`Self::publish_states`]) and,
    /// every second step, odometry. Panics on a trajectory for other joints.
    pub fn step(&mut self) {
        let now = Instant::now();
        if self.publish_world {
            let world = self.perception.publish(ObstacleArray {
                header: Header::new(builtin::Time::now(), "world"),
                obstacles: vec![],
            });
            self.publish_errors += u64::from(world.is_err());
        }
        self.take_trajectories(now);
        self.take_twists(now);
        let dt = now.duration_since(self.last).as_secs_f64().min(MAX_DT_S);
        self.last = now;
        if let Some(a) = &self.active {
            (self.q, self.qd) = a.sample(now);
        }
        let tw = self.base_twist(now);
        self.move_base(tw, dt);
        self.ticks += 1;
        if self.publish_states {
            self.publish_joint_state(self.joint_state(self.q));
        }
        if self.ticks.is_multiple_of(2) {
            self.publish_odometry(tw);
        }
    }

    fn take_trajectories(&mut self, now: Instant) {
        while let Ok(Some((t, _))) = self.traj_sub.take() {
            assert_eq!(t.joint_names, self.names, "trajectory joint names");
            let q0 = self.active.as_ref().map_or(self.q, |a| a.sample(now).0);
            self.active = Some(Active::new(&t, now, q0));
            self.trajectories += 1;
            self.last_traj = Some(t);
        }
    }

    fn take_twists(&mut self, now: Instant) {
        while let Ok(Some((t, _))) = self.twist_sub.take() {
            let tw = [t.linear.x, t.linear.y, t.angular.z];
            self.twist = (now, tw);
            self.twists += 1;
            self.max_twist = tw.iter().fold(self.max_twist, |m, c| m.max(c.abs()));
        }
    }

    /// The body twist the base follows now: the last `cmd_vel`, zero once it is stale.
    fn base_twist(&self, now: Instant) -> [f64; 3] {
        if now.duration_since(self.twist.0) > TWIST_TIMEOUT {
            [0.0; 3]
        } else {
            self.twist.1
        }
    }

    fn move_base(&mut self, tw: [f64; 3], dt: f64) {
        let (s, c) = self.base[2].sin_cos();
        self.base[0] += (c * tw[0] - s * tw[1]) * dt;
        self.base[1] += (s * tw[0] + c * tw[1]) * dt;
        self.base[2] += tw[2] * dt;
    }

    fn publish_odometry(&mut self, tw: [f64; 3]) {
        let mut o = Odometry {
            header: Header::new(builtin::Time::now(), "odom"),
            child_frame_id: "base_link".into(),
            ..Default::default()
        };
        o.pose.pose.position.x = self.base[0];
        o.pose.pose.position.y = self.base[1];
        o.pose.pose.orientation = yaw_quaternion(self.base[2]);
        o.twist.twist.linear.x = tw[0];
        o.twist.twist.linear.y = tw[1];
        o.twist.twist.angular.z = tw[2];
        self.publish_errors += u64::from(self.odom_pub.publish(o).is_err());
    }
}
