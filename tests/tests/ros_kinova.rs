//! `rgf-controller --hal dingo-kinova` against a fake ros2_kortex + Clearpath peer over real
//! DDS on loopback (RustDDS via ros2-client, like `ros_link.rs`).
//!
//! The controller runs as its own process with the real `KinovaArm` and the `cmd_vel` base
//! (the deploy config with `[base] driver = "cmd_vel"`). This test process is the robot's
//! other side: it publishes `sensor_msgs/JointState` (kortex joint order, plus a gripper
//! joint the controller must ignore) and `nav_msgs/Odometry`, subscribes to the
//! `trajectory_msgs/JointTrajectory` and `geometry_msgs/Twist` topics, and integrates what
//! it receives the way joint_trajectory_controller and the base would. Topics and joint
//! names are read from the same deploy config the controller loads.
//!
//! - The tool (forward kinematics of the peer's own joint and base state, not the
//!   controller's telemetry) must reach the subgoal, and the base must have moved.
//! - Bad joint states (NaN, a missing joint) are refused and counted without stopping.
//! - When the peer stops publishing joint states, the loop must stop on its own with the
//!   arm driver's state timeout ("hal: timeout"), send a stop trajectory ending at rest, and
//!   the process exit with a failure code.

use nalgebra::SVector;
use rgf_controller::app::{arm_joint_names, Setup};
use rgf_controller::kinematics::{self, Data};
use rgf_ros::hw::yaw_quaternion;
use rgf_ros::msgs::builtin;
use rgf_ros::msgs::geometry_msgs::Twist;
use rgf_ros::msgs::nav_msgs::Odometry;
use rgf_ros::msgs::rgf::ObstacleArray;
use rgf_ros::msgs::sensor_msgs::JointState;
use rgf_ros::msgs::std_msgs::Header;
use rgf_ros::msgs::trajectory_msgs::JointTrajectory;
use rgf_ros::node::{qos, Publisher, RosNode, Subscription};
use rgf_system_tests::last_json as json;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(path)
}

/// The rgf-controller binary as the system tests run it.
fn controller_bin() -> PathBuf {
    rgf_system_tests::deployed_bin("rgf-controller", "rgf-controller")
}

/// A copy of deploy/dinova/ with the cmd_vel base, removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new() -> Self {
        let dir = std::env::temp_dir().join(format!("rgf-ros-kinova-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        for f in [
            "controller.toml",
            "robot.toml",
            "hal.toml",
            "dingo_kinova.urdf",
        ] {
            std::fs::copy(repo("deploy/dinova").join(f), dir.join(f)).unwrap();
        }
        let hal = dir.join("hal.toml");
        let text = std::fs::read_to_string(&hal).unwrap();
        assert!(
            text.contains("driver = \"can\""),
            "hal.toml: update this test"
        );
        std::fs::write(
            &hal,
            text.replacen("driver = \"can\"", "driver = \"cmd_vel\"", 1),
        )
        .unwrap();
        Self(dir)
    }
    fn controller(&self) -> PathBuf {
        self.0.join("controller.toml")
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The controller process, killed when dropped.
struct Proc(Option<Child>);

impl Proc {
    fn start(config: &Path, domain: u16, subgoal: [f64; 3]) -> Self {
        let mut c = Command::new(controller_bin());
        c.env("ROS_DOMAIN_ID", domain.to_string())
            .env("RGF_DDS_NETWORKS", "127.0.0.1")
            .current_dir(repo(""))
            .stdin(Stdio::null())
            .stderr(Stdio::inherit())
            .stdout(Stdio::piped())
            .arg("--config")
            .arg(config)
            .args(["--hal", "dingo-kinova", "--json", "--ns", "robot1"])
            .args(["--duration", "90"])
            .arg("--subgoal")
            .arg(format!("{},{},{}", subgoal[0], subgoal[1], subgoal[2]));
        Self(Some(c.spawn().expect("rgf-controller")))
    }
    fn exited(&mut self) -> Option<ExitStatus> {
        self.0.as_mut().and_then(|c| c.try_wait().unwrap())
    }
    fn stdout(&mut self) -> String {
        let mut s = String::new();
        use std::io::Read;
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
            c.stdout.take().unwrap().read_to_string(&mut s).unwrap();
        }
        s
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The active trajectory, as joint_trajectory_controller holds it.
struct Active {
    start: Instant,
    q0: [f64; 6],
    points: Vec<(f64, [f64; 6], [f64; 6])>,
}

impl Active {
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

/// The fake ros2_kortex + Clearpath base.
struct Peer {
    _node: RosNode,
    names: [String; 6],
    js_pub: Publisher<JointState>,
    odom_pub: Publisher<Odometry>,
    traj_sub: Subscription<JointTrajectory>,
    twist_sub: Subscription<Twist>,
    /// Perception: an empty world, every step (the controller holds without it).
    perception: Publisher<ObstacleArray>,
    q: [f64; 6],
    qd: [f64; 6],
    active: Option<Active>,
    base: [f64; 3],
    twist: (Instant, [f64; 3]),
    last: Instant,
    publish_states: bool,
    trajectories: u64,
    twists: u64,
    max_twist: f64,
    last_traj: Option<JointTrajectory>,
    ticks: u64,
}

impl Peer {
    fn new(domain: u16, setup: &Setup) -> Self {
        std::env::set_var("RGF_DDS_NETWORKS", "127.0.0.1");
        let (k, b) = (&setup.hal.kinova, &setup.hal.base);
        let mut node = RosNode::new("robot1", "fake_kortex", domain).expect("peer node");
        let model_names = arm_joint_names(&setup.model);
        Self {
            names: core::array::from_fn(|i| format!("{}{}", k.joint_prefix, model_names[i])),
            js_pub: node
                .publisher(&k.joint_state_topic, qos::reliable(10))
                .unwrap(),
            odom_pub: node.publisher(&b.odom_topic, qos::reliable(10)).unwrap(),
            traj_sub: node
                .subscription(&k.trajectory_topic, qos::reliable(10))
                .unwrap(),
            twist_sub: node
                .subscription(&b.cmd_vel_topic, qos::reliable(10))
                .unwrap(),
            perception: node.publisher("obstacles", qos::sensor(1)).unwrap(),
            _node: node,
            q: setup.hal.mock.arm.initial_positions,
            qd: [0.0; 6],
            active: None,
            base: [0.0; 3],
            twist: (Instant::now(), [0.0; 3]),
            last: Instant::now(),
            publish_states: true,
            trajectories: 0,
            twists: 0,
            max_twist: 0.0,
            last_traj: None,
            ticks: 0,
        }
    }

    /// The 9-DoF state (base odometry pose, arm joints).
    fn q9(&self) -> [f64; 9] {
        let mut q = [0.0; 9];
        q[..3].copy_from_slice(&self.base);
        q[3..].copy_from_slice(&self.q);
        q
    }

    fn joint_state(&self, position: [f64; 6]) -> JointState {
        // ros2_kortex lists the joints in its own order and adds the gripper's.
        let order = [2usize, 0, 1, 5, 3, 4];
        let mut m = JointState {
            header: Header::new(builtin::Time::now(), ""),
            ..Default::default()
        };
        for &j in &order {
            m.name.push(self.names[j].clone());
            m.position.push(position[j]);
            m.velocity.push(self.qd[j]);
            m.effort.push(0.0);
        }
        // The gripper's finger (hal.toml gripper.joint: the controller's gripper driver reads
        // it, open), and a joint nobody reads, NaN: ignored by the arm and the gripper.
        for (name, p) in [
            ("right_finger_bottom_joint", 0.0),
            ("left_finger_bottom_joint", f64::NAN),
        ] {
            m.name.push(name.into());
            m.position.push(p);
            m.velocity.push(0.0);
            m.effort.push(0.0);
        }
        m
    }

    /// Takes what arrived, integrates 10 ms of arm and base, publishes the state.
    fn step(&mut self) {
        let now = Instant::now();
        let _ = self.perception.publish(ObstacleArray {
            header: Header::new(builtin::Time::now(), "world"),
            obstacles: vec![],
        });
        while let Ok(Some((t, _))) = self.traj_sub.take() {
            assert_eq!(t.joint_names, self.names, "trajectory joint names");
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
            // A new trajectory starts from the current desired state.
            let q0 = self.active.as_ref().map_or(self.q, |a| a.sample(now).0);
            self.active = Some(Active {
                start: now,
                q0,
                points,
            });
            self.trajectories += 1;
            self.last_traj = Some(t);
        }
        while let Ok(Some((t, _))) = self.twist_sub.take() {
            self.twist = (now, [t.linear.x, t.linear.y, t.angular.z]);
            self.twists += 1;
            self.max_twist = self.max_twist.max(
                t.linear
                    .x
                    .abs()
                    .max(t.linear.y.abs())
                    .max(t.angular.z.abs()),
            );
        }
        let dt = now.duration_since(self.last).as_secs_f64().min(0.05);
        self.last = now;
        if let Some(a) = &self.active {
            let (q, v) = a.sample(now);
            self.q = q;
            self.qd = v;
        }
        // twist_mux: no cmd_vel for 0.5 s → stop.
        let tw = if now.duration_since(self.twist.0) > Duration::from_millis(500) {
            [0.0; 3]
        } else {
            self.twist.1
        };
        let (s, c) = self.base[2].sin_cos();
        self.base[0] += (c * tw[0] - s * tw[1]) * dt;
        self.base[1] += (s * tw[0] + c * tw[1]) * dt;
        self.base[2] += tw[2] * dt;
        self.ticks += 1;
        if self.publish_states {
            let _ = self.js_pub.publish(self.joint_state(self.q));
        }
        if self.ticks.is_multiple_of(2) {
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
            let _ = self.odom_pub.publish(o);
        }
    }
}

const SUBGOAL: [f64; 3] = [1.0, 0.4, 0.6];
const TOL_M: f64 = 0.02;

#[test]
fn kinova_over_ros2_reaches_a_subgoal_and_stops_on_stale_joint_states() {
    let domain = 64;
    let scratch = Scratch::new();
    let setup = Setup::load(&scratch.controller()).expect("scratch config");
    let model = &setup.model;
    let mut data = Data::new(model);
    let ee_error = |q: [f64; 9], data: &mut Data<9>| {
        kinematics::forward(model, data, &SVector::from(q), &SVector::zeros());
        let p = data.frame_position(model.ee_frame());
        ((p.x - SUBGOAL[0]).powi(2) + (p.y - SUBGOAL[1]).powi(2) + (p.z - SUBGOAL[2]).powi(2))
            .sqrt()
    };
    let mut peer = Peer::new(domain, &setup);
    let e0 = ee_error(peer.q9(), &mut data);
    // The peer is up (its joint states flowing) before the controller starts, as ros2_kortex
    // is on the robot.
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(500) {
        peer.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut ctl = Proc::start(&scratch.controller(), domain, SUBGOAL);

    // Phase 1: reach the subgoal. A few bad joint states go out on the way.
    let t0 = Instant::now();
    let mut reached = None;
    let mut bad_sent = 0;
    while t0.elapsed() < Duration::from_secs(40) {
        peer.step();
        if peer.trajectories > 25 && bad_sent < 6 {
            let mut q = peer.q;
            if bad_sent % 2 == 0 {
                q[1] = f64::NAN;
                let _ = peer.js_pub.publish(peer.joint_state(q));
            } else {
                let mut m = peer.joint_state(q);
                m.name.remove(0);
                m.position.remove(0);
                m.velocity.remove(0);
                m.effort.remove(0);
                let _ = peer.js_pub.publish(m);
            }
            bad_sent += 1;
        }
        if let Some(st) = ctl.exited() {
            panic!("the controller exited early ({st}): {}", ctl.stdout());
        }
        let e = ee_error(peer.q9(), &mut data);
        if e < TOL_M {
            reached = Some((t0.elapsed(), e));
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let e = ee_error(peer.q9(), &mut data);
    eprintln!(
        "tool error {e0:.3} m -> {e:.4} m; {} trajectories, {} twists (max |twist| {:.3}), base at {:?}",
        peer.trajectories, peer.twists, peer.max_twist, peer.base
    );
    let (t_reach, _) = reached.unwrap_or_else(|| {
        panic!("the tool did not reach the subgoal: error {e0:.3} m -> {e:.3} m")
    });
    eprintln!("subgoal reached {:.1} s after start", t_reach.as_secs_f64());
    assert!(
        peer.trajectories > 25,
        "trajectories: {}",
        peer.trajectories
    );
    assert!(
        peer.twists > 25 && peer.max_twist > 0.01,
        "the base was never commanded"
    );
    let moved = (peer.base[0].powi(2) + peer.base[1].powi(2)).sqrt() + peer.base[2].abs();
    assert!(moved > 0.01, "the base did not move: {:?}", peer.base);

    // Phase 2: the arm driver goes silent (odometry continues).
    for _ in 0..50 {
        peer.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    peer.publish_states = false;
    let silent = Instant::now();
    let status = loop {
        peer.step();
        if let Some(st) = ctl.exited() {
            break st;
        }
        assert!(
            silent.elapsed() < Duration::from_secs(10),
            "the controller kept running without joint states"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    let exit_after = silent.elapsed();
    // Collect the last commands (deactivation's stop).
    let t = Instant::now();
    while t.elapsed() < Duration::from_millis(300) {
        peer.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = json(&ctl.stdout());
    eprintln!(
        "exited {:.2} s after the joint states stopped ({status}): stop_reason {}, drivers {}",
        exit_after.as_secs_f64(),
        out["stop_reason"],
        out["ros"]["hardware"]
    );
    assert!(
        !status.success(),
        "a stale-state stop must exit with a failure"
    );
    assert_eq!(out["stop_reason"], "hal: timeout");
    // state_timeout_s (0.1 s) + deceleration + shutdown: well under 3 s.
    assert!(exit_after < Duration::from_secs(3), "{exit_after:?}");
    let h = &out["ros"]["hardware"];
    assert!(h["joint_states_accepted"].as_u64().unwrap() > 100, "{h}");
    assert!(
        h["joint_states_rejected_non_finite"].as_u64().unwrap() >= 1,
        "{h}"
    );
    assert!(
        h["joint_states_rejected_missing_joint"].as_u64().unwrap() >= 1,
        "{h}"
    );
    assert!(h["arm_commands_published"].as_u64().unwrap() > 25, "{h}");
    assert!(h["odometry_accepted"].as_u64().unwrap() > 25, "{h}");
    assert!(h["twists_published"].as_u64().unwrap() > 25, "{h}");
    assert_eq!(h["publish_errors"], 0, "{h}");
    // The last trajectory is a stop: it ends at rest.
    let last = peer.last_traj.expect("trajectories");
    let end = last.points.last().expect("points");
    assert!(end.velocities.iter().all(|v| *v == 0.0), "{end:?}");
    // And the arm came to rest where that trajectory ends.
    assert!(peer.qd.iter().all(|v| *v == 0.0), "{:?}", peer.qd);
}
