//! The Gen3 Lite gripper over real DDS on loopback: the HAL's `KortexGripper` and the
//! controller's ROS 2 half (`rgf_ros::gripper`) against the fake ros2_kortex
//! `gen3_lite_2f_gripper_controller` of `rgf_system_tests::fake_gripper` (an
//! allow_stalling GripperActionController; it also publishes the finger joint in
//! `/joint_states` beside the arm's six), stepped on a thread of its own. Names (action,
//! joint, topic) come from the deploy hal.toml.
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
use rgf_ros::gripper::{GripperBridge, GripperCounters, GripperSide};
use rgf_ros::node::RosNode;
use rgf_system_tests::fake_gripper::{Ctl, FakeGripperController, SPEED_RAD_S, STALL_TIMEOUT_S};
use rgf_system_tests::repo;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Where the "object" stops the closing fingers, rad.
const CONTACT_RAD: f64 = 0.4;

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
        let mut fake = FakeGripperController::new(domain, server_hal, true);
        let ctl = fake.ctl();
        let server = {
            let stop = stop.clone();
            std::thread::spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    fake.step();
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
