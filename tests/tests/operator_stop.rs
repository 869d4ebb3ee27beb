//! The operator's safety inputs over DDS, against the real `rgf-controller` (mock HAL) on
//! loopback with a private ROS_DOMAIN_ID: this test process is the operator station, the
//! Clearpath e-stop publisher and ros2_kortex's `fault_controller` at once. For each input
//! it asserts the input while the robot moves, measures the time from the assertion to
//! zero velocity in the published joint states, checks that a resume is refused while the
//! input is asserted and accepted after, and that the robot moves again; at the end the
//! `--json` report must hold every stop with its cause, its time to a zero command within
//! the acceleration-limited ramp, and its resume.
//!
//! - `estop_pause_and_arm_fault_each_stop_within_the_ramp_and_resume`
//! - `a_lost_heartbeat_stops_and_a_resume_needs_it_back`

use rgf_ros::msgs::builtin;
use rgf_ros::msgs::diagnostic_msgs::DiagnosticArray;
use rgf_ros::msgs::example_interfaces;
use rgf_ros::msgs::rgf::ObstacleArray;
use rgf_ros::msgs::sensor_msgs::JointState;
use rgf_ros::msgs::std_msgs::{Bool, Header};
use rgf_ros::msgs::std_srvs::{self, TriggerRequest, TriggerResponse};
use rgf_ros::node::{qos, Client, Publisher, RosNode, Server, ServiceMapping, Subscription};
use rgf_system_tests::{deployed_bin, last_json, repo, ScratchDeploy};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Loop period of the deployed controller.toml (25 Hz).
const PERIOD_S: f64 = 0.04;
/// A subgoal far enough (5 m) that the robot is still on its way after every stop.
const FAR: &str = "4.0,3.0,0.6";
/// "Moving": some DoF faster than this (rad/s or m/s) in the joint states.
const MOVING: f64 = 0.15;
/// "At speed", for the e-stop: the base cruises at up to 1.3 m/s.
const FAST: f64 = 0.5;
/// "At rest": every DoF slower than this (the mock's measurement noise is ~0.002).
const AT_REST: f64 = 0.02;

struct Controller(Option<Child>);

impl Controller {
    fn start(config: &Path, domain: u16, ns: &str) -> Self {
        let mut c = Command::new(deployed_bin("rgf-controller", "rgf-controller"));
        c.env("ROS_DOMAIN_ID", domain.to_string())
            .env("RGF_DDS_NETWORKS", "127.0.0.1")
            .current_dir(repo(""))
            .args([
                "--config",
                config.to_str().unwrap(),
                "--hal",
                "mock",
                "--json",
            ])
            .args(["--ns", ns, "--duration", "60", "--subgoal", FAR])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        Self(Some(c.spawn().expect("rgf-controller")))
    }

    /// SIGTERM (a requested, controlled stop), then its `--json` report.
    fn finish(mut self) -> serde_json::Value {
        let mut c = self.0.take().unwrap();
        let st = Command::new("kill")
            .args(["-TERM", &c.id().to_string()])
            .status()
            .expect("kill");
        assert!(st.success());
        let t0 = Instant::now();
        while c.try_wait().unwrap().is_none() {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "no exit after SIGTERM"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        let mut s = String::new();
        use std::io::Read;
        c.stdout.take().unwrap().read_to_string(&mut s).unwrap();
        last_json(&s)
    }
}

impl Drop for Controller {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The operator station, Clearpath's e-stop and ros2_kortex's fault_controller.
struct Operator {
    _node: RosNode,
    perception: Publisher<ObstacleArray>,
    estop: Publisher<Bool>,
    fault: Publisher<example_interfaces::Bool>,
    heartbeat: Publisher<Header>,
    kortex_reset: Server<TriggerRequest, TriggerResponse>,
    pause: Client<TriggerRequest, TriggerResponse>,
    resume: Client<TriggerRequest, TriggerResponse>,
    reset: Client<TriggerRequest, TriggerResponse>,
    joints: Subscription<JointState>,
    diag: Subscription<DiagnosticArray>,
    last_tick: Option<Instant>,
    ticks: u32,
    /// Heartbeats sent while true.
    beating: bool,
    /// The arm's fault state this fake fault_controller publishes (at 100 Hz).
    in_fault: bool,
    kortex_resets: u32,
    speed: Option<f64>,
    halt_cause: Option<String>,
}

impl Operator {
    fn new(domain: u16, ns: &str) -> Self {
        std::env::set_var("RGF_DDS_NETWORKS", "127.0.0.1");
        let mut n = RosNode::new(ns, "rgf_test_operator", domain).expect("operator node");
        let m = ServiceMapping::Enhanced;
        let trig = |n: &mut RosNode, s: &str| {
            n.client::<TriggerRequest, TriggerResponse>(s, std_srvs::PACKAGE, std_srvs::TRIGGER, m)
                .unwrap()
        };
        Self {
            perception: n.publisher("obstacles", qos::sensor(1)).unwrap(),
            estop: n
                .publisher("/platform/emergency_stop", qos::latched(1))
                .unwrap(),
            fault: n
                .publisher("/fault_controller/internal_fault", qos::reliable(1))
                .unwrap(),
            heartbeat: n.publisher("operator/heartbeat", qos::sensor(1)).unwrap(),
            kortex_reset: n
                .server(
                    "/fault_controller/reset_fault",
                    example_interfaces::PACKAGE,
                    std_srvs::TRIGGER,
                    m,
                )
                .unwrap(),
            pause: trig(&mut n, "pause"),
            resume: trig(&mut n, "resume"),
            reset: trig(&mut n, "reset_fault"),
            joints: n.subscription("joint_states", qos::sensor(1)).unwrap(),
            diag: n.subscription("diagnostics", qos::reliable(10)).unwrap(),
            _node: n,
            last_tick: None,
            ticks: 0,
            beating: false,
            in_fault: false,
            kortex_resets: 0,
            speed: None,
            halt_cause: None,
        }
    }

    /// Publishes perception (an empty world), the heartbeat and the fault state at 10 Hz
    /// (the fault state at 100 Hz), answers ros2_kortex's reset, reads what arrived.
    fn spin(&mut self) {
        if self
            .last_tick
            .is_none_or(|t| t.elapsed() >= Duration::from_millis(10))
        {
            self.last_tick = Some(Instant::now());
            self.ticks += 1;
            self.fault
                .publish(example_interfaces::Bool {
                    data: self.in_fault,
                })
                .unwrap();
            if self.ticks % 10 == 1 {
                self.perception
                    .publish(ObstacleArray {
                        header: Header::new(builtin::Time::now(), "world"),
                        obstacles: vec![],
                    })
                    .unwrap();
                if self.beating {
                    self.heartbeat
                        .publish(Header::new(builtin::Time::now(), ""))
                        .unwrap();
                }
            }
        }
        while let Ok(Some((id, _))) = self.kortex_reset.receive_request() {
            self.kortex_resets += 1;
            self.in_fault = false;
            self.kortex_reset
                .send_response(
                    id,
                    TriggerResponse {
                        success: true,
                        message: String::new(),
                    },
                )
                .unwrap();
        }
        while let Ok(Some((j, _))) = self.joints.take() {
            self.speed = Some(j.velocity.iter().fold(0.0, |m: f64, v| m.max(v.abs())));
        }
        while let Ok(Some((d, _))) = self.diag.take() {
            for s in &d.status {
                if s.name.ends_with("rgf_controller: loop") {
                    let c = s.value("halt_cause").filter(|c| !c.is_empty());
                    self.halt_cause = c.map(str::to_string);
                }
            }
        }
    }

    fn until(&mut self, what: &str, timeout: Duration, cond: impl Fn(&Self) -> bool) -> f64 {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            self.spin();
            if cond(self) {
                return t0.elapsed().as_secs_f64();
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        panic!("{what}: not within {timeout:?} (speed {:?})", self.speed);
    }

    /// Spins (publishing) for `d`.
    fn spin_for(&mut self, d: Duration) {
        let t0 = Instant::now();
        while t0.elapsed() < d {
            self.spin();
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn moving(&mut self) {
        self.until("moving", Duration::from_secs(20), |o| {
            o.speed.is_some_and(|s| s > MOVING)
        });
    }

    /// Spins until at rest; the time it took (s), measured in the joint states.
    fn wait_at_rest(&mut self) -> f64 {
        self.until("at rest", Duration::from_secs(5), |o| {
            o.speed.is_some_and(|s| s < AT_REST)
        })
    }

    /// Calls one of our services (re-sent once a second until answered: a request sent
    /// before discovery matched the server is lost).
    fn call(&mut self, which: &str) -> TriggerResponse {
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(10) {
            let c = match which {
                "pause" => &self.pause,
                "resume" => &self.resume,
                _ => &self.reset,
            };
            let id = c.send_request(TriggerRequest::default()).unwrap();
            let sent = Instant::now();
            while sent.elapsed() < Duration::from_secs(1) {
                let c = match which {
                    "pause" => &self.pause,
                    "resume" => &self.resume,
                    _ => &self.reset,
                };
                if let Ok(Some((rid, r))) = c.receive_response() {
                    if rid == id {
                        eprintln!("{which}: {} {:?}", r.success, r.message);
                        return r;
                    }
                }
                self.spin();
                std::thread::sleep(Duration::from_millis(2));
            }
        }
        panic!("{which}: no answer within 10 s");
    }

    fn estop(&mut self, on: bool) {
        self.estop.publish(Bool { data: on }).unwrap();
    }
}

/// Asserts an input while moving; returns the measured time to rest (s).
fn stop_measured(op: &mut Operator, what: &str, assert: impl FnOnce(&mut Operator)) -> f64 {
    stop_measured_at(op, what, MOVING, assert)
}

/// As [`stop_measured`], once some DoF moves faster than `speed`.
fn stop_measured_at(
    op: &mut Operator,
    what: &str,
    speed: f64,
    assert: impl FnOnce(&mut Operator),
) -> f64 {
    op.until("moving fast enough", Duration::from_secs(20), |o| {
        o.speed.is_some_and(|s| s > speed)
    });
    let v = op.speed.unwrap();
    assert(op);
    let t = op.wait_at_rest();
    eprintln!("{what}: at rest {t:.3} s after the assertion (moving at {v:.3} when asserted)");
    op.until("halt in diagnostics", Duration::from_secs(2), |o| {
        o.halt_cause.is_some()
    });
    t
}

/// Checks the report's stops: causes in order, each ramped to zero within the
/// acceleration-limited bound (plus the tick it waited for and the last partial tick),
/// each resumed; `measured`: the joint-state times, which include the drives' lag and DDS.
fn check_report(r: &serde_json::Value, causes: &[&str], measured: &[f64]) {
    let stops = r["operator"]["stops"].as_array().expect("operator.stops");
    assert_eq!(stops.len(), causes.len(), "{stops:?}");
    for ((s, cause), m) in stops.iter().zip(causes).zip(measured) {
        assert_eq!(s["cause"], *cause, "{s}");
        let zero = s["to_zero_s"].as_f64().expect("reached zero");
        let bound = s["ramp_bound_s"].as_f64().unwrap();
        eprintln!(
            "{cause}: command zero after {zero:.3} s, ramp bound {bound:.3} s (speed {:.3}), joint states at rest after {m:.3} s, resumed after {:.2} s",
            s["speed_at_assertion"].as_f64().unwrap(),
            s["resumed_after_s"].as_f64().unwrap_or(f64::NAN)
        );
        assert!(bound > 0.05, "{cause}: the robot was not moving: {s}");
        assert!(zero <= bound + 2.0 * PERIOD_S + 1e-6, "{cause}: {s}");
        assert!(*m <= bound + 0.5, "{cause}: at rest only after {m} s: {s}");
        assert!(s["resumed_after_s"].as_f64().is_some(), "{cause}: {s}");
    }
    assert_eq!(r["stop_reason"], "requested");
}

/// The tests of this file run one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn estop_pause_and_arm_fault_each_stop_within_the_ramp_and_resume() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let domain = 81;
    let ctl = Controller::start(&repo("deploy/dinova/controller.toml"), domain, "op1");
    let mut op = Operator::new(domain, "op1");
    let mut measured = Vec::new();

    // E-stop (latched Bool): stop, resume refused while asserted, released + resume moves.
    // At speed: the e-stop is measured where the ramp is longest.
    measured.push(stop_measured_at(&mut op, "e-stop", FAST, |o| o.estop(true)));
    assert_eq!(op.halt_cause.as_deref(), Some("e-stop"));
    assert!(
        !op.call("resume").success,
        "resumed under an asserted e-stop"
    );
    op.estop(false);
    op.spin_for(Duration::from_millis(300));
    assert!(
        op.speed.unwrap() < AT_REST,
        "releasing the e-stop alone moved the robot"
    );
    assert!(op.call("resume").success);

    // Pause service.
    measured.push(stop_measured(&mut op, "pause", |o| {
        assert!(o.call("pause").success);
    }));
    assert_eq!(op.halt_cause.as_deref(), Some("paused by the operator"));
    assert!(op.call("resume").success);

    // ros2_kortex's fault state: resume refused until reset_fault (forwarded to kortex).
    measured.push(stop_measured(&mut op, "arm fault", |o| o.in_fault = true));
    assert_eq!(op.halt_cause.as_deref(), Some("arm fault"));
    assert!(!op.call("resume").success, "resumed with the arm in fault");
    assert!(op.call("reset_fault").success);
    assert_eq!(op.kortex_resets, 1, "reset_fault did not reach ros2_kortex");
    op.spin_for(Duration::from_millis(300));
    assert!(op.call("resume").success);
    op.moving();

    let r = ctl.finish();
    check_report(&r, &["estop", "pause", "arm_fault"], &measured);
    let c = &r["ros"]["operator"];
    assert_eq!(c["estop_asserted"], 1, "{c}");
    assert_eq!(c["arm_faults"], 1, "{c}");
    assert!(c["resumes_refused"].as_u64().unwrap() >= 2, "{c}");
}

#[test]
fn a_lost_heartbeat_stops_and_a_resume_needs_it_back() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let s = ScratchDeploy::new("heartbeat");
    s.edit(
        "hal.toml",
        "heartbeat_timeout_s = 0.0",
        "heartbeat_timeout_s = 0.5",
    );
    let domain = 82;
    let ctl = Controller::start(&s.path("controller.toml"), domain, "op2");
    let mut op = Operator::new(domain, "op2");
    op.beating = true;
    let t = stop_measured(&mut op, "heartbeat lost", |o| o.beating = false);
    assert_eq!(op.halt_cause.as_deref(), Some("heartbeat lost"));
    assert!(!op.call("resume").success, "resumed without a heartbeat");
    op.beating = true;
    op.spin_for(Duration::from_millis(300));
    assert!(op.call("resume").success);
    op.moving();
    let r = ctl.finish();
    // The stop is asserted when the timeout runs out, 0.5 s after the last heartbeat.
    check_report(&r, &["heartbeat_lost"], &[t - 0.5]);
}
