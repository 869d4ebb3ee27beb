//! The ROS 2 link over loopback with real processes and real DDS (RustDDS via ros2-client):
//! `rgf-planner node` and `rgf-controller` (mock HAL) as separate processes, observed from
//! this test process as a third DDS participant. Each test runs on its own ROS_DOMAIN_ID,
//! with DDS restricted to 127.0.0.1, and is bounded in time (children are killed on drop).
//!
//! - `planner_and_controller_reach_a_grasp`: the tool reaches the grasp candidate.
//! - `killing_the_planner_holds_and_restarting_resumes`: the controller reports `holding`
//!   within the watchdog time after SIGKILL of the planner, and `running` again after a
//!   restart.
//! - `two_robots_do_not_cross_talk`: two robots in two namespaces on one domain each reach
//!   their own candidate, and neither controller sees the other's subgoals.

use rgf_ros::msgs::diagnostic_msgs::DiagnosticArray;
use rgf_ros::msgs::geometry_msgs::{Pose, PoseStamped, Quaternion};
use rgf_ros::msgs::rgf::ObstacleArray;
use rgf_ros::msgs::{builtin, std_msgs::Header};
use rgf_ros::node::{qos, Publisher, RosNode, Subscription};
use rgf_system_tests::last_json as json;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A built binary of the workspace (built on demand when this crate is tested alone).
/// A path under the repository root.
fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(path)
}

fn bin(name: &str, package: &str) -> PathBuf {
    rgf_system_tests::deployed_bin(name, package)
}

/// A child process killed (SIGKILL) when dropped.
struct Proc(Option<Child>, &'static str);

impl Proc {
    fn kill(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
    /// Waits for the exit (bounded) and returns stdout.
    fn output(mut self, timeout: Duration) -> String {
        let mut c = self.0.take().unwrap();
        let t0 = Instant::now();
        while c.try_wait().unwrap().is_none() {
            if t0.elapsed() > timeout {
                let _ = c.kill();
                panic!("{} did not exit within {timeout:?}", self.1);
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let mut s = String::new();
        use std::io::Read;
        c.stdout.take().unwrap().read_to_string(&mut s).unwrap();
        s
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill();
    }
}

fn env(c: &mut Command, domain: u16) -> &mut Command {
    c.env("ROS_DOMAIN_ID", domain.to_string())
        .env("RGF_DDS_NETWORKS", "127.0.0.1")
        .current_dir(repo(""))
        .stdin(Stdio::null())
        .stderr(Stdio::inherit())
}

fn controller(domain: u16, ns: &str, duration_s: f64) -> Proc {
    let mut c = Command::new(bin("rgf-controller", "rgf-controller"));
    env(&mut c, domain)
        .args([
            "--config",
            "deploy/dinova/controller.toml",
            "--hal",
            "mock",
            "--json",
        ])
        .args(["--ns", ns, "--duration", &duration_s.to_string()])
        .stdout(Stdio::piped());
    Proc(Some(c.spawn().expect("rgf-controller")), "rgf-controller")
}

/// deploy/dinova/planner.toml (its shipped budget: the binaries are optimised builds) with
/// position tracking only and the robot model named by path, written once per test process: rewriting it for every planner let a second planner's write
/// truncate the file while the first was reading it ("missing field `cycle`", that robot
/// never planned).
fn planner_config() -> PathBuf {
    static PATH: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    PATH.get_or_init(write_planner_config).clone()
}

fn write_planner_config() -> PathBuf {
    let text = std::fs::read_to_string(repo("deploy/dinova/planner.toml")).unwrap();
    let text: String = text
        .lines()
        .map(|l| {
            if l.starts_with("robot =") {
                // The copy lives in the temp folder: name the repository's model by path.
                format!("robot = {:?}\n", repo("deploy/dinova/robot.toml"))
            } else if l.starts_with("orientation_constrained") {
                // Position tracking only: with the orientation tracked too, the mock arm
                // can reach a joint range its HAL refuses (a controlled stop).
                "orientation_constrained = false\n".to_string()
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let path =
        std::env::temp_dir().join(format!("rgf-ros-test-planner-{}.toml", std::process::id()));
    // Write beside, then rename: a reader sees the old file or the whole new one.
    let tmp = path.with_extension("toml.part");
    std::fs::write(&tmp, text).unwrap();
    std::fs::rename(&tmp, &path).unwrap();
    path
}

fn planner(domain: u16, ns: &str, duration_s: f64) -> Proc {
    let mut c = Command::new(bin("rgf-planner", "rgf-planner"));
    let cfg = planner_config();
    env(&mut c, domain)
        .args(["node", "--config", cfg.to_str().unwrap(), "--json"])
        .args(["--ns", ns, "--duration", &duration_s.to_string()])
        .stdout(Stdio::piped());
    Proc(Some(c.spawn().expect("rgf-planner")), "rgf-planner")
}

/// This test's own DDS participant: publishes a robot's grasp candidate, watches its tool
/// pose and the controller's diagnostics.
struct Observer {
    _node: RosNode,
    cand: Publisher<PoseStamped>,
    perception: Publisher<ObstacleArray>,
    last_perception: Option<Instant>,
    ee: Subscription<PoseStamped>,
    diag: Subscription<DiagnosticArray>,
    target: [f64; 3],
    orientation: [f64; 4],
    last_ee: Option<[f64; 3]>,
    mode: Option<String>,
    last_cand: Option<Instant>,
}

impl Observer {
    fn new(domain: u16, ns: &str, (target, orientation): ([f64; 3], [f64; 4])) -> Self {
        std::env::set_var("RGF_DDS_NETWORKS", "127.0.0.1");
        let mut node = RosNode::new(ns, "rgf_test_observer", domain).expect("observer node");
        Self {
            cand: node.publisher("grasp_candidate", qos::reliable(1)).unwrap(),
            perception: node.publisher("obstacles", qos::sensor(1)).unwrap(),
            last_perception: None,
            ee: node.subscription("ee_pose", qos::sensor(1)).unwrap(),
            diag: node.subscription("diagnostics", qos::reliable(10)).unwrap(),
            _node: node,
            target,
            orientation,
            last_ee: None,
            mode: None,
            last_cand: None,
        }
    }

    /// Publishes the candidate at 2 Hz and perception (an empty world) at 10 Hz, and reads
    /// what arrived.
    fn spin(&mut self) {
        if self
            .last_perception
            .is_none_or(|t| t.elapsed() >= Duration::from_millis(100))
        {
            let _ = self.perception.publish(ObstacleArray {
                header: Header::new(builtin::Time::now(), "world"),
                obstacles: vec![],
            });
            self.last_perception = Some(Instant::now());
        }
        if self
            .last_cand
            .is_none_or(|t| t.elapsed() >= Duration::from_millis(500))
        {
            let [x, y, z, w] = self.orientation;
            let _ = self.cand.publish(PoseStamped {
                header: Header::new(builtin::Time::now(), "world"),
                pose: Pose {
                    position: self.target.into(),
                    orientation: Quaternion { x, y, z, w },
                },
            });
            self.last_cand = Some(Instant::now());
        }
        while let Ok(Some((p, _))) = self.ee.take() {
            self.last_ee = Some(p.pose.position.into());
        }
        while let Ok(Some((d, _))) = self.diag.take() {
            for s in &d.status {
                if s.name.ends_with("rgf_controller: loop") {
                    let m = s.value("mode").map(str::to_string);
                    if m != self.mode {
                        eprintln!("{}: mode {:?} -> {:?}", s.hardware_id, self.mode, m);
                    }
                    self.mode = m;
                }
            }
        }
    }

    fn error(&self) -> Option<f64> {
        self.last_ee.map(|e| {
            (0..3)
                .map(|i| (e[i] - self.target[i]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
    }

    /// Spins until `cond` holds or `timeout`; returns the time it took.
    fn until(
        &mut self,
        timeout: Duration,
        mut cond: impl FnMut(&Self) -> bool,
    ) -> Option<Duration> {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            self.spin();
            if cond(self) {
                return Some(t0.elapsed());
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        None
    }
}

/// The tests of this file run one at a time (each starts several processes on 2 cores).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

const GRASP_TOL_M: f64 = 0.02;
/// A grasp candidate (position; orientation x, y, z, w) that the planner solves from the
/// mock robot's start (a dev-set grasp moved into the robot's frame).
const TARGET: ([f64; 3], [f64; 4]) = (
    [-0.739279, 0.874504, 0.710611],
    [-0.29766032, -0.64140341, -0.29766032, 0.64140341],
);

#[test]
fn planner_and_controller_reach_a_grasp() {
    let _serial = serial();
    let domain = 61;
    let ctl = controller(domain, "robot1", 30.0);
    let _pl = planner(domain, "robot1", 30.0);
    let mut obs = Observer::new(domain, "robot1", TARGET);
    let t = obs.until(Duration::from_secs(28), |o| {
        o.error().is_some_and(|e| e < GRASP_TOL_M) && o.mode.as_deref() == Some("running")
    });
    let err = obs.error();
    assert!(
        t.is_some(),
        "no grasp: tool error {err:?}, mode {:?}",
        obs.mode
    );
    eprintln!(
        "grasp reached after {:.1} s (tool error {:.4} m)",
        t.unwrap().as_secs_f64(),
        err.unwrap()
    );
    drop(_pl);
    let out = json(&ctl.output(Duration::from_secs(40)));
    let ros = &out["ros"];
    eprintln!("controller ROS 2 report: {ros}");
    assert_eq!(ros["counters"]["rejected_out_of_order"], 0);
    assert!(ros["counters"]["subgoals_accepted"].as_u64().unwrap() > 10);
    // Loopback latency (publish stamp → bridge), 10 Hz: printed above; a sanity bound
    // only, as the test machine is shared (≈ 0.3 ms p50 unloaded).
    assert!(ros["subgoal_latency"]["p50_us"].as_f64().unwrap() < 50_000.0);
}

#[test]
fn killing_the_planner_holds_and_restarting_resumes() {
    let _serial = serial();
    let domain = 62;
    let _ctl = controller(domain, "robot1", 45.0);
    let mut pl = planner(domain, "robot1", 45.0);
    let mut obs = Observer::new(domain, "robot1", TARGET);
    let running = obs.until(Duration::from_secs(20), |o| {
        o.mode.as_deref() == Some("running")
    });
    assert!(running.is_some(), "never running: mode {:?}", obs.mode);
    // Run a little, then kill the planner without warning.
    obs.until(Duration::from_secs(2), |_| false);
    pl.kill();
    let held = obs.until(Duration::from_secs(5), |o| {
        o.mode.as_deref() == Some("holding")
    });
    // Watchdog: the subgoal validity (planner.toml: 0.5 s) or loop.subgoal_timeout_s (1 s),
    // plus one planner period and one loop tick.
    let held = held.expect("the controller did not hold after the planner died");
    eprintln!(
        "holding {:.3} s after SIGKILL of the planner",
        held.as_secs_f64()
    );
    assert!(held <= Duration::from_millis(1_200), "held after {held:?}");
    let _pl2 = planner(domain, "robot1", 30.0);
    let resumed = obs.until(Duration::from_secs(20), |o| {
        o.mode.as_deref() == Some("running")
    });
    let resumed = resumed.expect("the controller did not resume after the planner restarted");
    eprintln!(
        "running again {:.3} s after the restart",
        resumed.as_secs_f64()
    );
}

#[test]
fn two_robots_do_not_cross_talk() {
    let _serial = serial();
    let domain = 63;
    let t2 = ([-0.739279, 1.274504, 0.710611], TARGET.1);
    let c1 = controller(domain, "robot1", 30.0);
    let c2 = controller(domain, "robot2", 30.0);
    let p1 = planner(domain, "robot1", 30.0);
    let p2 = planner(domain, "robot2", 30.0);
    let mut o1 = Observer::new(domain, "robot1", TARGET);
    let mut o2 = Observer::new(domain, "robot2", t2);
    let t0 = Instant::now();
    let (mut ok1, mut ok2) = (false, false);
    while t0.elapsed() < Duration::from_secs(28) && !(ok1 && ok2) {
        o1.spin();
        o2.spin();
        ok1 |= o1.error().is_some_and(|e| e < GRASP_TOL_M);
        ok2 |= o2.error().is_some_and(|e| e < GRASP_TOL_M);
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(
        ok1 && ok2,
        "robot1 error {:?}, robot2 error {:?}",
        o1.error(),
        o2.error()
    );
    drop((p1, p2));
    let (r1, r2) = (
        json(&c1.output(Duration::from_secs(40))),
        json(&c2.output(Duration::from_secs(40))),
    );
    for r in [&r1, &r2] {
        let c = &r["ros"]["counters"];
        eprintln!("{}: {c}", r["ros"]["namespace"]);
        // Another planner's subgoals would interleave sequence numbers (out of order).
        assert_eq!(c["rejected_out_of_order"], 0);
        assert_eq!(r["rejected_inputs"], 0);
    }
}
