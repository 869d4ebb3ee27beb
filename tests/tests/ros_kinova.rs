//! `rgf-controller --hal dingo-kinova` against a fake ros2_kortex + Clearpath peer over real
//! DDS on loopback (RustDDS via ros2-client, like `ros_link.rs`).
//!
//! The controller runs as its own process with the real `KinovaArm` and the `cmd_vel` base
//! (the deploy config with `[base] driver = "cmd_vel"`, `fake_kortex::cmd_vel_deploy`). This
//! test process is the robot's other side, `rgf_system_tests::fake_kortex::FakeKortex`: it
//! publishes `sensor_msgs/JointState` (kortex joint order, plus gripper joints the arm driver
//! must ignore) and `nav_msgs/Odometry`, subscribes to the `trajectory_msgs/JointTrajectory`
//! and `geometry_msgs/Twist` topics, and integrates what it receives the way
//! joint_trajectory_controller and the base would. Topics and joint names are read from the
//! same deploy config the controller loads.
//!
//! - The tool (forward kinematics of the peer's own joint and base state, not the
//!   controller's telemetry) must reach the subgoal, and the base must have moved.
//! - Bad joint states (NaN, a missing joint) are refused and counted without stopping.
//! - When the peer stops publishing joint states, the loop must stop on its own with the
//!   arm driver's state timeout ("hal: timeout"), send a stop trajectory ending at rest, and
//!   the process exit with a failure code.

use nalgebra::SVector;
use rgf_controller::app::Setup;
use rgf_controller::kinematics::{self, Data};
use rgf_system_tests::fake_kortex::{cmd_vel_deploy, FakeKortex};
use rgf_system_tests::{last_json as json, repo};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The rgf-controller binary as the system tests run it.
fn controller_bin() -> PathBuf {
    rgf_system_tests::deployed_bin("rgf-controller", "rgf-controller")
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

const SUBGOAL: [f64; 3] = [1.0, 0.4, 0.6];
const TOL_M: f64 = 0.02;

#[test]
fn kinova_over_ros2_reaches_a_subgoal_and_stops_on_stale_joint_states() {
    let domain = 64;
    let scratch = cmd_vel_deploy("ros-kinova");
    let config = scratch.path("controller.toml");
    let setup = Setup::load(&config).expect("scratch config");
    let model = &setup.model;
    let mut data = Data::new(model);
    let ee_error = |q: [f64; 9], data: &mut Data<9>| {
        kinematics::forward(model, data, &SVector::from(q), &SVector::zeros());
        let p = data.frame_position(model.ee_frame());
        ((p.x - SUBGOAL[0]).powi(2) + (p.y - SUBGOAL[1]).powi(2) + (p.z - SUBGOAL[2]).powi(2))
            .sqrt()
    };
    let mut peer = FakeKortex::new(domain, &setup);
    let e0 = ee_error(peer.q9(), &mut data);
    // The peer is up (its joint states flowing) before the controller starts, as ros2_kortex
    // is on the robot.
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(500) {
        peer.step();
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut ctl = Proc::start(&config, domain, SUBGOAL);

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
                peer.publish_joint_state(peer.joint_state(q));
            } else {
                let mut m = peer.joint_state(q);
                m.name.remove(0);
                m.position.remove(0);
                m.velocity.remove(0);
                m.effort.remove(0);
                peer.publish_joint_state(m);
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
