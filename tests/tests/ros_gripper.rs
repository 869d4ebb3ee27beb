//! The Gen3 Lite gripper over real DDS on loopback: the HAL's `KortexGripper` and the
//! controller's ROS 2 half (`rgf_ros::gripper`) against a fake ros2_kortex
//! `gen3_lite_2f_gripper_controller` written here with ros2-client's action server.
//!
//! The fake behaves as `position_controllers/GripperActionController` does with
//! ros2_kortex's `allow_stalling: true`: it accepts every goal (preempting, i.e. canceling,
//! the running one), moves the finger joint at a finite speed (0.6 rad/s, the URDF's limit),
//! succeeds `reached_goal` within 0.01 rad of the goal, or `stalled` once the fingers have
//! not moved for 1 s short of it (an object between them), publishes goal statuses and the
//! finger joint in `/joint_states` beside the arm's six. It also publishes position feedback,
//! which the Jazzy controller does not (the driver does not need it; it is counted here).
//! Names (action, joint, topic) come from the deploy hal.toml.
//!
//! - Closing on an "object" (the fingers stop at 0.4 rad): the driver reports it held, at
//!   that position, no sooner than contact + the stall timeout.
//! - Opening: not held, open.
//! - A goal the server aborts: the driver's read fails with a device fault, latched.

use rgf_controller::app::Setup;
use rgf_hal::config::HalConfig;
use rgf_hal::gripper::{GripperError, GripperParams, GripperTimeout, KortexGripper};
use rgf_hal::{
    Clock, Error, ErrorKind, Gripper, GripperCommand, GripperState, Lifecycle, WallClock,
};
use rgf_ros::gripper::action_api::{
    self as act, action_msgs, builtin_interfaces, ActionTypeName, GoalId, GoalStatusEnum,
    ServiceMapping,
};
use rgf_ros::gripper::{GripperBridge, GripperCounters, GripperSide};
use rgf_ros::msgs::builtin;
use rgf_ros::msgs::control_msgs::{
    GripperCommandFeedback, GripperCommandGoal, GripperCommandResult, ACTION,
};
use rgf_ros::msgs::sensor_msgs::JointState;
use rgf_ros::msgs::std_msgs::Header;
use rgf_ros::node::{qos, Publisher, RosNode};
use rgf_system_tests::repo;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The fake controller's parameters (GripperActionController defaults, URDF speed).
const SPEED_RAD_S: f64 = 0.6;
const GOAL_TOLERANCE_RAD: f64 = 0.01;
const STALL_TIMEOUT_S: f64 = 1.0;
const STALL_VELOCITY: f64 = 0.001;
/// Where the "object" stops the closing fingers, rad.
const CONTACT_RAD: f64 = 0.4;

type Server = act::ActionServer<GripperCommandGoal, GripperCommandResult, GripperCommandFeedback>;

/// What the test tells the fake, and what it saw.
#[derive(Debug, Default)]
struct Ctl {
    contact_rad: Option<f64>,
    abort_next: bool,
    /// (position, max_effort) of every goal received.
    goals: Vec<(f64, f64)>,
    feedback_sent: u64,
    results_sent: u64,
}

struct ActiveGoal {
    id: GoalId,
    target: f64,
    max_effort: f64,
    last_move: Instant,
    abort_at: Option<Instant>,
}

/// The fake ros2_kortex gripper controller.
struct FakeGripperController {
    node: RosNode,
    server: Server,
    js_pub: Publisher<JointState>,
    names: Vec<String>,
    q: f64,
    last: Instant,
    active: Option<ActiveGoal>,
    results: BTreeMap<GoalId, (GoalStatusEnum, GripperCommandResult)>,
    statuses: BTreeMap<GoalId, GoalStatusEnum>,
    waiting: Vec<(act::RmwRequestId, GoalId)>,
    ctl: Arc<Mutex<Ctl>>,
}

impl FakeGripperController {
    fn new(domain: u16, hal: &HalConfig, ctl: Arc<Mutex<Ctl>>) -> Self {
        let mut node = RosNode::new("robot1", "fake_gripper_controller", domain).expect("node");
        let name = node.name(&hal.gripper.action).unwrap();
        let q = || qos::reliable(10);
        let server = node
            .node
            .create_action_server(
                ServiceMapping::Enhanced,
                &name,
                &ActionTypeName::new(ACTION.0, ACTION.1),
                act::ActionServerQosPolicies {
                    goal_service: q(),
                    result_service: q(),
                    cancel_service: q(),
                    feedback_publisher: q(),
                    status_publisher: qos::latched(1),
                },
            )
            .expect("action server");
        let mut names: Vec<String> = (1..=6)
            .map(|i| format!("{}joint_{i}", hal.kinova.joint_prefix))
            .collect();
        names.push(format!("{}{}", hal.kinova.joint_prefix, hal.gripper.joint));
        Self {
            js_pub: node
                .publisher(&hal.kinova.joint_state_topic, qos::reliable(10))
                .unwrap(),
            node,
            server,
            names,
            q: 0.0,
            last: Instant::now(),
            active: None,
            results: BTreeMap::new(),
            statuses: BTreeMap::new(),
            waiting: Vec::new(),
            ctl,
        }
    }

    fn finish(&mut self, status: GoalStatusEnum, stalled: bool, reached: bool) {
        if let Some(g) = self.active.take() {
            let r = GripperCommandResult {
                position: self.q,
                effort: g.max_effort,
                stalled,
                reached_goal: reached,
            };
            self.results.insert(g.id, (status, r));
            self.statuses.insert(g.id, status);
            self.publish_statuses();
        }
    }

    fn publish_statuses(&self) {
        let status_list = self
            .statuses
            .iter()
            .map(|(id, s)| action_msgs::GoalStatus {
                goal_info: action_msgs::GoalInfo {
                    goal_id: *id,
                    stamp: builtin_interfaces::Time::now(),
                },
                status: *s,
            })
            .collect();
        self.server
            .send_goal_statuses(action_msgs::GoalStatusArray { status_list })
            .expect("statuses");
    }

    fn step(&mut self) {
        let now = Instant::now();
        let dt = now.duration_since(self.last).as_secs_f64().min(0.05);
        self.last = now;
        while let Some((req, g)) = self.server.receive_goal().expect("goal read") {
            let (position, max_effort) = (g.goal.command.position, g.goal.command.max_effort);
            let abort = {
                let mut c = self.ctl.lock().unwrap();
                c.goals.push((position, max_effort));
                std::mem::take(&mut c.abort_next)
            };
            // A new goal preempts the running one.
            self.finish(GoalStatusEnum::Canceled, false, false);
            self.server
                .send_goal_response(
                    req,
                    act::SendGoalResponse {
                        accepted: true,
                        stamp: builtin_interfaces::Time::now(),
                    },
                )
                .expect("goal response");
            self.active = Some(ActiveGoal {
                id: g.goal_id,
                target: position.clamp(0.0, 0.85),
                max_effort,
                last_move: now,
                abort_at: abort.then(|| now + Duration::from_millis(300)),
            });
            self.statuses.insert(g.goal_id, GoalStatusEnum::Executing);
            self.publish_statuses();
        }
        // ros2-client keeps a cancel request's goal id private: the fake cancels the running
        // goal (the driver only ever cancels its current one).
        while let Some((req, _)) = self.server.receive_cancel_request().expect("cancel read") {
            let running = self.active.as_ref().map(|g| g.id);
            self.finish(GoalStatusEnum::Canceled, false, false);
            let goals_canceling = running
                .map(|goal_id| action_msgs::GoalInfo {
                    goal_id,
                    stamp: builtin_interfaces::Time::now(),
                })
                .into_iter()
                .collect::<Vec<_>>();
            self.server
                .send_cancel_response(
                    req,
                    action_msgs::CancelGoalResponse {
                        return_code: if running.is_some() {
                            action_msgs::CancelGoalResponseEnum::None
                        } else {
                            action_msgs::CancelGoalResponseEnum::UnknownGoal
                        },
                        goals_canceling,
                    },
                )
                .expect("cancel response");
        }
        while let Some((req, r)) = self.server.receive_result_request().expect("result read") {
            self.waiting.push((req, r.goal_id));
        }
        // The fingers.
        let contact = self.ctl.lock().unwrap().contact_rad;
        if let Some(g) = &mut self.active {
            let old = self.q;
            let mut q = old + (g.target - old).clamp(-SPEED_RAD_S * dt, SPEED_RAD_S * dt);
            if let Some(c) = contact.filter(|c| old <= *c && q > *c) {
                q = c;
            }
            self.q = q;
            let v = if dt > 0.0 { (q - old) / dt } else { 0.0 };
            let (target, abort_at, max_effort) = (g.target, g.abort_at, g.max_effort);
            if v.abs() > STALL_VELOCITY {
                g.last_move = now;
            }
            let since_move = now.duration_since(g.last_move).as_secs_f64();
            let id = g.id;
            if abort_at.is_some_and(|t| now >= t) {
                self.finish(GoalStatusEnum::Aborted, false, false);
            } else if (target - q).abs() < GOAL_TOLERANCE_RAD {
                self.finish(GoalStatusEnum::Succeeded, false, true);
            } else if since_move > STALL_TIMEOUT_S {
                // allow_stalling: true — a stall is a success.
                self.finish(GoalStatusEnum::Succeeded, true, false);
            } else {
                let fb = GripperCommandFeedback {
                    position: q,
                    effort: max_effort,
                    stalled: false,
                    reached_goal: false,
                };
                self.server.send_feedback(id, fb).expect("feedback");
                self.ctl.lock().unwrap().feedback_sent += 1;
            }
        }
        // Answer the result requests whose goal has ended.
        let mut i = 0;
        while i < self.waiting.len() {
            let (req, id) = self.waiting[i];
            if let Some((status, result)) = self.results.get(&id).copied() {
                self.server
                    .send_result(req, act::GetResultResponse { status, result })
                    .expect("result");
                self.ctl.lock().unwrap().results_sent += 1;
                self.waiting.swap_remove(i);
            } else {
                i += 1;
            }
        }
        let mut position = vec![0.0; 6];
        position.push(self.q);
        self.js_pub
            .publish(JointState {
                header: Header::new(builtin::Time::now(), ""),
                name: self.names.clone(),
                velocity: vec![0.0; 7],
                effort: vec![0.0; 7],
                position,
            })
            .expect("joint state");
        let _ = &self.node;
    }
}

/// Reads every 40 ms until `done` (or `max`); every state seen.
fn wait(
    g: &mut KortexGripper,
    clock: &WallClock,
    max: Duration,
    done: impl Fn(&GripperState) -> bool,
) -> (Result<GripperState, GripperError>, Duration) {
    let t0 = Instant::now();
    loop {
        std::thread::sleep(Duration::from_millis(40));
        let r = g.read(clock.now());
        match &r {
            Ok(s) if !done(s) && t0.elapsed() < max => {}
            _ => return (r, t0.elapsed()),
        }
    }
}

/// The fake controller and the driver's ROS 2 half on their own threads, on `domain`; the
/// driver (configured, active) stays on the test thread.
struct Rig {
    stop: Arc<AtomicBool>,
    ctl: Arc<Mutex<Ctl>>,
    server: std::thread::JoinHandle<()>,
    bridge: std::thread::JoinHandle<GripperCounters>,
    driver: KortexGripper,
    clock: WallClock,
}

impl Rig {
    /// The fake serves `server_hal`'s names, the driver uses `client_hal`'s.
    fn start(domain: u16, server_hal: &HalConfig, client_hal: &HalConfig) -> Self {
        std::env::set_var("RGF_DDS_NETWORKS", "127.0.0.1");
        let stop = Arc::new(AtomicBool::new(false));
        let ctl = Arc::new(Mutex::new(Ctl::default()));
        let server = {
            let (hal, stop, ctl) = (server_hal.clone(), stop.clone(), ctl.clone());
            std::thread::spawn(move || {
                let mut s = FakeGripperController::new(domain, &hal, ctl);
                while !stop.load(Ordering::Relaxed) {
                    s.step();
                    std::thread::sleep(Duration::from_millis(5));
                }
            })
        };
        let epoch = Instant::now();
        let (mut driver, link) =
            KortexGripper::new(GripperParams::from_config(&client_hal.gripper));
        let bridge = {
            let (side, stop) = (GripperSide::from_config(link, client_hal), stop.clone());
            std::thread::spawn(move || -> GripperCounters {
                let mut node = RosNode::new("robot1", "rgf_gripper", domain).expect("node");
                let mut b = GripperBridge::new(&mut node, side).expect("gripper bridge");
                let clock = WallClock::with_epoch(epoch);
                while !stop.load(Ordering::Relaxed) {
                    b.spin(&node, &|| clock.now());
                    std::thread::sleep(Duration::from_millis(2));
                }
                b.counters()
            })
        };
        let mut clock = WallClock::with_epoch(epoch);
        driver.configure(&mut clock).unwrap();
        // Discovery on loopback takes a moment: activation waits for the first finger
        // position.
        let mut tries = 0;
        while let Err(e) = driver.activate(&mut clock) {
            tries += 1;
            assert!(tries < 5, "no finger position from the fake: {e}");
        }
        // Let the action's service endpoints match too (positions flow meanwhile).
        let (s, _) = wait(&mut driver, &clock, Duration::from_millis(1000), |_| false);
        let s = s.expect("state before the first goal");
        assert!(s.position.abs() < 1e-9 && !s.held && !s.moving, "{s:?}");
        Self {
            stop,
            ctl,
            server,
            bridge,
            driver,
            clock,
        }
    }

    /// Stops both threads; the bridge's counters.
    fn stop(self) -> (GripperCounters, Arc<Mutex<Ctl>>) {
        self.stop.store(true, Ordering::Relaxed);
        self.server.join().expect("fake server");
        (self.bridge.join().expect("bridge"), self.ctl)
    }
}

fn deploy_hal() -> HalConfig {
    Setup::load(&repo("deploy/dinova/controller.toml"))
        .expect("deploy config")
        .hal
}

#[test]
fn gripper_over_ros2_holds_an_object_and_an_aborted_goal_is_a_fault() {
    let hal = deploy_hal();
    let closed = hal.gripper.closed_position_rad;
    let mut rig = Rig::start(67, &hal, &hal);
    let (ctl, clock) = (rig.ctl.clone(), rig.clock);
    let driver = &mut rig.driver;

    // 1. Close on an object.
    ctl.lock().unwrap().contact_rad = Some(CONTACT_RAD);
    let close = GripperCommand {
        position: 1.0,
        max_effort: 0.5,
    };
    driver.command(clock.now(), close).unwrap();
    let (s, took) = wait(driver, &clock, Duration::from_secs(8), |s| !s.moving);
    let s = s.expect("closing");
    eprintln!(
        "closed on the object in {:.2} s: position {:.3} ({:.3} rad), held {}",
        took.as_secs_f64(),
        s.position,
        s.position * closed,
        s.held
    );
    assert!(s.held, "closing on an object must report it held: {s:?}");
    assert!(
        (s.position * closed - CONTACT_RAD).abs() < 0.01,
        "held at {} rad, the object is at {CONTACT_RAD}",
        s.position * closed
    );
    let min = CONTACT_RAD / SPEED_RAD_S + STALL_TIMEOUT_S - 0.1;
    assert!(
        took.as_secs_f64() > min,
        "held after {took:?}: before contact + stall timeout ({min:.2} s)"
    );
    {
        let c = ctl.lock().unwrap();
        assert_eq!(c.goals.len(), 1, "one goal for one command: {:?}", c.goals);
        let (p, e) = c.goals[0];
        assert!(
            (p - closed).abs() < 1e-9,
            "goal position {p} rad, closed is {closed}"
        );
        assert!(
            (e - 0.5 * hal.gripper.max_effort_full).abs() < 1e-9,
            "max_effort {e}"
        );
    }

    // 2. Open: released.
    let open = GripperCommand {
        position: 0.0,
        max_effort: 0.5,
    };
    driver.command(clock.now(), open).unwrap();
    let (s, _) = wait(driver, &clock, Duration::from_secs(5), |s| !s.moving);
    let s = s.expect("opening");
    assert!(!s.held && s.position < 0.02, "{s:?}");

    // 3. The server aborts the next goal: a latched device fault.
    ctl.lock().unwrap().abort_next = true;
    driver.command(clock.now(), close).unwrap();
    let (r, took) = wait(driver, &clock, Duration::from_secs(3), |_| false);
    let e = r.expect_err("an aborted goal must be a fault");
    eprintln!("aborted goal -> {e} after {:.2} s", took.as_secs_f64());
    assert!(matches!(e, GripperError::Aborted { .. }), "{e}");
    assert_eq!(e.kind(), ErrorKind::DeviceFault);
    assert_eq!(driver.command(clock.now(), open).unwrap_err(), e, "latched");

    let (c, ctl) = rig.stop();
    let fake = ctl.lock().unwrap();
    eprintln!(
        "bridge {c:?}; fake: {} feedback, {} results",
        fake.feedback_sent, fake.results_sent
    );
    assert_eq!(
        (c.goals_sent, c.goals_accepted, c.results),
        (3, 3, 3),
        "{c:?}"
    );
    assert!(c.feedback > 10, "{c:?}");
    assert!(c.positions_accepted > 50, "{c:?}");
    assert_eq!(
        (c.send_errors, c.read_errors, c.events_dropped),
        (0, 0, 0),
        "{c:?}"
    );
    assert_eq!(c.positions_rejected, 0, "{c:?}");
}

#[test]
fn a_goal_without_an_action_server_is_an_accept_timeout() {
    // The driver looks for a controller that is not there; the fake still publishes the
    // finger joint (so the state is fresh) and serves the deployed name.
    let hal = deploy_hal();
    let mut client = hal.clone();
    client.gripper.action = "/no_such_gripper_controller/gripper_cmd".into();
    let mut rig = Rig::start(68, &hal, &client);
    let close = GripperCommand {
        position: 1.0,
        max_effort: 0.5,
    };
    let t0 = rig.clock.now();
    rig.driver.command(t0, close).unwrap();
    let (r, _) = wait(&mut rig.driver, &rig.clock, Duration::from_secs(5), |_| {
        false
    });
    let waited = rig.clock.now().secs_since(t0);
    let e = r.expect_err("a goal nobody serves must fail");
    eprintln!("no server -> {e} after {waited:.2} s");
    assert!(
        matches!(
            e,
            GripperError::Timeout {
                what: GripperTimeout::Accept,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(e.kind(), ErrorKind::Timeout);
    let limit = client.gripper.accept_timeout_s;
    assert!(waited >= limit && waited < limit + 0.5, "{waited} s");
    let (c, ctl) = rig.stop();
    // Held back until a server is discovered: never sent, nothing reached the fake.
    assert_eq!(c.goals_sent, 0, "{c:?}");
    assert!(ctl.lock().unwrap().goals.is_empty());
    assert!(c.positions_accepted > 20, "{c:?}");
}
