//! The mock HAL end to end: real drivers over simulated devices, simulated time.
//! (The counting allocator counts per thread, so the harness's threads do not interfere.)

use std::time::Duration;

use rgf_hal::alloc_count::{count_this_thread as allocs, CountingAlloc};
use rgf_hal::can::CanFrame;
use rgf_hal::config::HalConfig;
use rgf_hal::mecanum::Mecanum;
use rgf_hal::mock::gripper::MockGripper;
use rgf_hal::mock::{Fault, MockRobot};
use rgf_hal::puma::codec::{self, mode, Faults};
use rgf_hal::traits::{Base, ROBOT_DOF};
use rgf_hal::{
    Clock, Error, ErrorKind, Gripper, GripperCommand, Lifecycle, LifecycleState, Robot, SimClock,
};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

const TICK: Duration = Duration::from_millis(40);

fn cfg() -> HalConfig {
    // The deployed robot model's limits (checked against robot.toml and the URDF by the
    // config's unit tests).
    HalConfig::load(
        concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/hal.toml"),
        &rgf_hal::config::ModelLimits::dinova(),
    )
    .unwrap()
}

fn active() -> (MockRobot, SimClock) {
    let mut r = MockRobot::from_config(&cfg());
    let mut c = SimClock::default();
    r.configure(&mut c).unwrap();
    r.activate(&mut c).unwrap();
    (r, c)
}

fn cmd(base: [f64; 3], arm: [f64; 6]) -> [f64; ROBOT_DOF] {
    let mut q = [0.0; ROBOT_DOF];
    q[..3].copy_from_slice(&base);
    q[3..].copy_from_slice(&arm);
    q
}

#[test]
fn lifecycle_order_is_enforced() {
    let mut r = MockRobot::from_config(&cfg());
    let mut c = SimClock::default();
    let e = r.write(c.now(), &[0.0; ROBOT_DOF]).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::NotActive);
    assert_eq!(r.read(c.now()).unwrap_err().kind(), ErrorKind::NotActive);
    assert_eq!(
        r.activate(&mut c).unwrap_err().kind(),
        ErrorKind::InvalidTransition
    );
    r.configure(&mut c).unwrap();
    assert_eq!(
        r.write(c.now(), &[0.0; ROBOT_DOF]).unwrap_err().kind(),
        ErrorKind::NotActive
    );
    r.activate(&mut c).unwrap();
    assert_eq!(r.lifecycle_state(), LifecycleState::Active);
    assert_eq!(
        r.configure(&mut c).unwrap_err().kind(),
        ErrorKind::InvalidTransition
    );
    r.deactivate(&mut c).unwrap();
    assert_eq!(
        r.write(c.now(), &[0.0; ROBOT_DOF]).unwrap_err().kind(),
        ErrorKind::NotActive
    );
    r.shutdown(&mut c).unwrap();
    assert_eq!(r.lifecycle_state(), LifecycleState::Finalized);
    assert_eq!(
        r.shutdown(&mut c).unwrap_err().kind(),
        ErrorKind::InvalidTransition
    );
}

#[test]
fn activation_configures_every_puma_like_the_spec() {
    let (mut r, _c) = active();
    let bus = r.bus_mut();
    for d in &bus.bank.devices {
        assert_eq!(d.mode(), mode::SPEED, "device {}", d.device);
        assert!(d.faults().is_clear());
    }
    // Activation took a few exchanges, not the whole timeout.
    assert!(_c.now() < rgf_hal::Time::from_millis(200), "{:?}", _c.now());
}

#[test]
fn base_tracks_and_odometry_matches_the_simulated_wheels() {
    let (mut r, mut c) = active();
    let v = 0.5;
    for _ in 0..75 {
        c.advance(TICK);
        r.read(c.now()).unwrap();
        r.write(c.now(), &cmd([v, 0.0, 0.0], [0.0; 6])).unwrap();
    }
    // Spec §1.9 / §2.4: vx = 0.5 → 10 rad/s per wheel → ±2291.83 RPM (sign per direction).
    // (Commanded on the base directly: the robot's world→body conversion adds odometry yaw.)
    c.advance(TICK);
    r.robot.base.read(c.now()).unwrap();
    r.robot
        .base
        .write(
            c.now(),
            rgf_hal::BodyTwist {
                vx: 0.5,
                vy: 0.0,
                wz: 0.0,
            },
        )
        .unwrap();
    let bus = r.bus_mut();
    for (dev, sign) in [(2u8, 1.0), (3, -1.0), (4, 1.0), (5, -1.0)] {
        let sp = bus.bank.device(dev).unwrap().setpoint_rpm();
        assert!((sp - sign * 2291.83).abs() < 0.01, "device {dev}: {sp}");
    }
    let s = r.read(c.now()).unwrap();
    // Independent odometry: true motor revolutions of the simulated Pumas through the FK.
    let p = r.base().params().clone();
    let bus = r.bus_mut();
    let dtheta: [f64; 4] = core::array::from_fn(|w| {
        let rev = bus.bank.device(p.devices[w]).unwrap().revolutions();
        codec::rev_to_wheel_rad(rev, p.gear[w])
    });
    let truth = Mecanum { r: 0.05, k: 0.4954 }.forward(dtheta);
    // Positions are requested at write and answered before the next read, so odometry lags
    // the truth by up to one tick of travel (0.5 m/s × 40 ms = 0.02 m).
    let lag = truth.vx - s.q[0];
    assert!(
        (0.0..0.025).contains(&lag),
        "odom x {} vs wheels {}",
        s.q[0],
        truth.vx
    );
    // Ramp at 1 m/s² to 0.5 m/s takes 0.5 s: x ≈ 0.5·(3 − 0.25) minus lag.
    assert!(s.q[0] > 1.2 && s.q[0] < 1.4, "x = {}", s.q[0]);
    assert!(s.q[1].abs() < 0.01 && s.q[2].abs() < 0.01);
    assert!((s.qd[0] - v).abs() < 0.03, "vx {}", s.qd[0]);
}

#[test]
fn world_frame_command_uses_yaw() {
    let (mut r, mut c) = active();
    // Rotate to ~90° then drive world +y: the base must move along world y.
    let mut s = r.read(c.now()).unwrap();
    while s.q[2] < core::f64::consts::FRAC_PI_2 - 0.02 {
        c.advance(TICK);
        s = r.read(c.now()).unwrap();
        let w = (core::f64::consts::FRAC_PI_2 - s.q[2]).clamp(0.0, 1.0);
        r.write(c.now(), &cmd([0.0, 0.0, w], [0.0; 6])).unwrap();
    }
    let (x0, y0) = (s.q[0], s.q[1]);
    for _ in 0..50 {
        c.advance(TICK);
        r.read(c.now()).unwrap();
        r.write(c.now(), &cmd([0.0, 0.3, 0.0], [0.0; 6])).unwrap();
    }
    let s = r.read(c.now()).unwrap();
    assert!(s.q[1] - y0 > 0.4, "dy {}", s.q[1] - y0);
    assert!((s.q[0] - x0).abs() < 0.05, "dx {}", s.q[0] - x0);
    // The body moved forward (vx > 0 in its own frame).
    assert!(r.base().output_twist().vx > 0.25);
}

#[test]
fn arm_tracks_velocity_through_trajectories() {
    let (mut r, mut c) = active();
    let q0 = r.read(c.now()).unwrap().q;
    for _ in 0..50 {
        c.advance(TICK);
        r.read(c.now()).unwrap();
        r.write(c.now(), &cmd([0.0; 3], [0.1, -0.1, 0.0, 0.0, 0.0, 0.2]))
            .unwrap();
    }
    let s = r.read(c.now()).unwrap();
    // 2 s at 0.1 rad/s (minus the acceleration ramp and lag).
    let d1 = s.q[3] - q0[3];
    assert!(d1 > 0.17 && d1 < 0.205, "joint_1 moved {d1}");
    assert!((s.q[4] - q0[4] + d1).abs() < 0.02);
    assert!((s.qd[3] - 0.1).abs() < 0.01);
    assert!(r.robot.arm.stats().commands_tx >= 50);
}

/// A braking arm stops where the driver's reference ramp ends, passing it by no more than
/// about its velocity lag allows (v·τ, `[mock.arm] tau_s`), so it comes back no more.
/// With constant-velocity trajectories, each replaced a period later by a slower one, the
/// simulated JTC's desired position stepped back while the arm braked: the arm passed its
/// final position by 3.3 mrad at 0.05 rad/s (v·τ = 1.5 mrad) and came back at half its
/// speed (safety episode 2590 of seed 1: 0.8 mm into a box top). Checked on the
/// simulator's true joint state at 1 ms, for several speeds and each joint.
#[test]
fn a_braking_arm_stops_where_its_reference_ends() {
    let tau = cfg().mock.arm.tau_s;
    for speed in [0.05, 0.1, 0.217, 0.4] {
        let (mut r, mut c) = active();
        let go = [speed; 6];
        let mut farthest = [f64::NEG_INFINITY; 6];
        for k in 0..80 {
            r.read(c.now()).unwrap();
            let command = if k < 30 { go } else { [0.0; 6] };
            r.write(c.now(), &cmd([0.0; 3], command)).unwrap();
            for _ in 0..40 {
                c.advance(Duration::from_millis(1));
                r.arm_sim.step(c.now());
                let q = r.arm_sim.positions();
                for j in 0..6 {
                    farthest[j] = farthest[j].max(q[j]);
                }
            }
        }
        let (q, v, end) = (
            r.arm_sim.positions(),
            r.arm_sim.velocities(),
            r.robot.arm.reference(),
        );
        for j in 0..6 {
            let joint = j + 1;
            assert!(
                v[j].abs() < 1e-4,
                "speed {speed}, joint {joint}: still moving {}",
                v[j]
            );
            assert!(
                (q[j] - end[j]).abs() < 1e-4,
                "speed {speed}, joint {joint}: rests at {} not {}",
                q[j],
                end[j]
            );
            let past = farthest[j] - end[j];
            // 1.25: the wrists pass by up to 1.11 v·τ, their simulated acceleration limit
            // (5 rad/s²) being below their driver's ramp (8.6); the other joints 0.08-0.74.
            // Constant-velocity trajectories gave 0.30-2.68 v·τ (2.3-2.7 at the wrists).
            assert!(
                past <= 1.25 * speed * tau,
                "speed {speed}, joint {joint}: passed its end by {past} rad (v·τ = {})",
                speed * tau
            );
        }
    }
}

/// The driver's own stops (deactivation between two writes; commands that stop coming)
/// start where the JTC is, on the last trajectory sent, so the arm comes back from the
/// farthest point it reached by no more than its velocity lag makes it overshoot: measured
/// 0.0–1.86 v·τ (the most at the wrists, whose simulated 5 rad/s² is below the 8.6 rad/s²
/// the stop trajectory asks). Started from the reference at the last write, deactivation
/// 30 ms after a write brought the wrists back by 2.35–2.69 v·τ. Without writes the JTC
/// holds its last point after the horizon and the driver's stop finds the arm there: 0.74–1.04.
#[test]
fn the_drivers_own_stops_do_not_pull_the_arm_back() {
    let tau = cfg().mock.arm.tau_s;
    for (speed, stale) in [(0.1, false), (0.3, false), (0.1, true), (0.3, true)] {
        let (mut r, mut c) = active();
        let mut farthest = [f64::NEG_INFINITY; 6];
        let mut step = |r: &mut MockRobot, c: &mut SimClock, ms: u64| {
            for _ in 0..ms {
                c.advance(Duration::from_millis(1));
                r.arm_sim.step(c.now());
                let q = r.arm_sim.positions();
                for j in 0..6 {
                    farthest[j] = farthest[j].max(q[j]);
                }
            }
        };
        for _ in 0..30 {
            r.read(c.now()).unwrap();
            r.write(c.now(), &cmd([0.0; 3], [speed; 6])).unwrap();
            step(&mut r, &mut c, 40);
        }
        r.read(c.now()).unwrap();
        r.write(c.now(), &cmd([0.0; 3], [speed; 6])).unwrap();
        if stale {
            // No more writes: the driver stops the arm after command_timeout_s.
            for _ in 0..50 {
                step(&mut r, &mut c, 40);
                let _ = r.read(c.now());
            }
        } else {
            step(&mut r, &mut c, 30);
            r.deactivate(&mut c).unwrap();
            step(&mut r, &mut c, 2000);
        }
        let q = r.arm_sim.positions();
        for j in 0..6 {
            let back = farthest[j] - q[j];
            assert!(
                back <= 2.0 * speed * tau,
                "speed {speed}, stale {stale}, joint {}: came back {back} rad (v·τ = {})",
                j + 1,
                speed * tau
            );
        }
    }
}

fn assert_controlled_stop(r: &mut MockRobot, c: &mut SimClock, expect: ErrorKind) {
    let mut saw = None;
    let mut prev = r.base().output_twist().vx;
    for _ in 0..50 {
        c.advance(TICK);
        if let Err(e) = r.read(c.now()) {
            saw.get_or_insert(e.kind());
        }
        let _ = r.write(
            c.now(),
            &cmd([0.5, 0.0, 0.0], [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]),
        );
        let vx = r.base().output_twist().vx;
        // Ramped at ≤ 1 m/s² · 40 ms per tick.
        assert!(prev - vx <= 0.04 + 1e-9, "ramp {prev} → {vx}");
        prev = vx;
    }
    assert_eq!(saw, Some(expect));
    assert_eq!(r.base().output_twist(), rgf_hal::BodyTwist::ZERO);
}

fn drive(r: &mut MockRobot, c: &mut SimClock, n: usize) {
    for _ in 0..n {
        c.advance(TICK);
        r.read(c.now()).unwrap();
        r.write(
            c.now(),
            &cmd([0.5, 0.0, 0.0], [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]),
        )
        .unwrap();
    }
}

#[test]
fn wheel_fault_stops_the_base() {
    let (mut r, mut c) = active();
    drive(&mut r, &mut c, 25);
    r.inject(Fault::WheelFault {
        wheel: 2,
        bits: Faults::OVER_CURRENT,
    });
    assert_controlled_stop(&mut r, &mut c, ErrorKind::DeviceFault);
    let e = r.base().latched_fault().unwrap();
    assert!(
        e.to_string().contains("device 5") && e.to_string().contains("over-current"),
        "{e}"
    );
    // The other wheels came to rest too.
    for d in &r.bus_mut().bank.devices {
        assert!(
            d.rpm().abs() < 1.0,
            "device {} at {} rpm",
            d.device,
            d.rpm()
        );
    }
    // Deactivate clears the latch; reactivation reconfigures.
    r.inject(Fault::ClearAll);
    r.deactivate(&mut c).unwrap();
    r.activate(&mut c).unwrap();
    drive(&mut r, &mut c, 5);
}

#[test]
fn power_reset_is_a_device_fault() {
    let (mut r, mut c) = active();
    drive(&mut r, &mut c, 25);
    r.inject(Fault::WheelPowerReset { wheel: 0 });
    assert_controlled_stop(&mut r, &mut c, ErrorKind::DeviceFault);
    assert!(r
        .base()
        .latched_fault()
        .unwrap()
        .to_string()
        .contains("power reset"));
}

#[test]
fn silent_wheel_is_a_timeout() {
    let (mut r, mut c) = active();
    drive(&mut r, &mut c, 25);
    r.inject(Fault::WheelSilent { wheel: 1 });
    assert_controlled_stop(&mut r, &mut c, ErrorKind::Timeout);
}

#[test]
fn bus_off_is_a_bus_error() {
    let (mut r, mut c) = active();
    drive(&mut r, &mut c, 25);
    r.inject(Fault::BusOff);
    let mut kinds = Vec::new();
    for _ in 0..5 {
        c.advance(TICK);
        if let Err(e) = r.read(c.now()) {
            kinds.push(e.kind());
        }
        assert!(r.write(c.now(), &[0.0; ROBOT_DOF]).is_err());
    }
    assert!(kinds.iter().all(|k| *k == ErrorKind::Bus) && kinds.len() == 5);
    // With the host silenced, the Pumas' own command timeout stops the wheels.
    r.inject(Fault::ClearAll);
    r.bus_mut().set_bus_off(true);
    for _ in 0..30 {
        c.advance(TICK);
        let _ = r.read(c.now());
    }
    r.bus_mut().set_bus_off(false);
    let now = c.now();
    rgf_hal::can::CanTransport::advance(r.bus_mut(), now);
    for d in &r.bus_mut().bank.devices {
        assert!(
            d.rpm().abs() < 1.0 && !d.faults().is_clear(),
            "device {} {} rpm",
            d.device,
            d.rpm()
        );
    }
}

#[test]
fn arm_silent_is_a_timeout_and_the_arm_is_stopped() {
    let (mut r, mut c) = active();
    drive(&mut r, &mut c, 25);
    r.inject(Fault::ArmSilent);
    let mut saw = None;
    for _ in 0..25 {
        c.advance(TICK);
        if let Err(e) = r.read(c.now()) {
            saw.get_or_insert(e.kind());
        }
        let _ = r.write(c.now(), &cmd([0.0; 3], [0.1, 0.0, 0.0, 0.0, 0.0, 0.0]));
    }
    assert_eq!(saw, Some(ErrorKind::Timeout));
    assert!(r.robot.arm.stats().self_stops >= 1);
    assert_eq!(r.robot.arm.output_velocity(), [0.0; 6]);
}

#[test]
fn corrupt_and_unknown_frames_are_counted_and_ignored() {
    let (mut r, mut c) = active();
    drive(&mut r, &mut c, 5);
    let junk = [
        CanFrame {
            id: 0x0202_1542,
            extended: true,
            rtr: false,
            len: 2,
            data: [1; 8],
        }, // bad DLC
        CanFrame {
            id: 0x0202_2003,
            extended: true,
            rtr: false,
            len: 0,
            data: [0; 8],
        }, // ACK class
        CanFrame {
            id: 0x0000_0140,
            extended: true,
            rtr: false,
            len: 0,
            data: [0; 8],
        }, // heartbeat
        CanFrame {
            id: 0x123,
            extended: false,
            rtr: false,
            len: 8,
            data: [0xFF; 8],
        }, // 11-bit
        CanFrame {
            id: 0x0202_1549,
            extended: true,
            rtr: false,
            len: 4,
            data: [9; 8],
        }, // device 9
        CanFrame {
            id: 0x0202_1542,
            extended: true,
            rtr: false,
            len: 250,
            data: [7; 8],
        }, // corrupt len
    ];
    let before = r.base().stats();
    for f in junk {
        r.inject(Fault::Frame(f));
    }
    drive(&mut r, &mut c, 5);
    let after = r.base().stats();
    assert_eq!(after.decode_errors - before.decode_errors, 5);
    assert_eq!(after.unknown_device - before.unknown_device, 1);
}

#[test]
fn command_watchdog_stops_the_base() {
    let (mut r, mut c) = active();
    drive(&mut r, &mut c, 25);
    // The caller stops writing; reads continue.
    let mut stale = false;
    for _ in 0..40 {
        c.advance(TICK);
        let s = r.robot.base.read(c.now()).unwrap();
        stale |= s.command_stale;
    }
    assert!(stale);
    assert_eq!(r.base().stats().watchdog_trips, 1);
    for d in &r.bus_mut().bank.devices {
        assert!(d.rpm().abs() < 1.0);
    }
}

#[test]
fn out_of_range_commands_are_refused() {
    let (mut r, mut c) = active();
    c.advance(TICK);
    r.read(c.now()).unwrap();
    let e = r
        .write(c.now(), &cmd([5.0, 0.0, 0.0], [0.0; 6]))
        .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::OutOfRange);
    let e = r
        .write(c.now(), &cmd([0.0; 3], [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]))
        .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::OutOfRange);
}

#[test]
fn deactivate_decelerates_and_disables() {
    let (mut r, mut c) = active();
    drive(&mut r, &mut c, 25);
    let t0 = c.now();
    r.deactivate(&mut c).unwrap();
    // 0.5 m/s at 1 m/s² needs ≥ 0.5 s of ramp.
    assert!(c.now().secs_since(t0) >= 0.49, "{}", c.now().secs_since(t0));
    for d in &r.bus_mut().bank.devices {
        assert_eq!(d.mode(), mode::VOLTAGE);
        assert_eq!(d.setpoint_rpm(), 0.0);
    }
}

#[test]
fn same_seed_same_run() {
    let run = || {
        let (mut r, mut c) = active();
        let mut out = Vec::new();
        for i in 0..50 {
            c.advance(TICK);
            let s = r.read(c.now()).unwrap();
            out.push(s.q);
            let w = (i as f64 * 0.1).sin() * 0.3;
            r.write(c.now(), &cmd([0.2, w, w], [w * 0.2; 6])).unwrap();
        }
        out
    };
    assert_eq!(run(), run());
}

#[test]
fn sixty_seconds_of_25hz_ticks_allocate_nothing() {
    let (mut r, mut c) = active();
    let wall = std::time::Instant::now();
    let before = allocs();
    let mut ticks = 0;
    for i in 0..1500 {
        c.advance(TICK);
        let s = r.read(c.now()).unwrap();
        let w = (i as f64 * 0.01).sin() * 0.3;
        r.write(c.now(), &cmd([0.2 - 0.1 * s.qd[0], w, w], [w * 0.2; 6]))
            .unwrap();
        ticks += 1;
    }
    let n = allocs() - before;
    let elapsed = wall.elapsed();
    eprintln!("60 s simulated at 25 Hz in {elapsed:?} wall ({ticks} ticks)");
    assert_eq!(n, 0, "allocations in the cyclic path");
    assert_eq!(ticks, 1500);
    assert!(r.base().stats().decode_errors == 0);
}

#[test]
fn sixty_seconds_of_gripper_picks_allocate_nothing() {
    let mut g = MockGripper::from_config(&cfg());
    let mut c = SimClock::default();
    g.configure(&mut c).unwrap();
    g.activate(&mut c).unwrap();
    g.set_object(Some(0.04));
    let before = allocs();
    let (mut grasps, mut held_before) = (0, false);
    for i in 0..1500 {
        c.advance(TICK);
        let s = g.read(c.now()).unwrap();
        grasps += usize::from(s.held && !held_before);
        held_before = s.held;
        // Close for 3 s, open for 3 s, commanded every tick.
        let position = if (i / 75) % 2 == 0 { 1.0 } else { 0.0 };
        g.command(
            c.now(),
            GripperCommand {
                position,
                max_effort: 0.5,
            },
        )
        .unwrap();
    }
    assert_eq!(
        allocs() - before,
        0,
        "allocations in the gripper's cyclic path"
    );
    assert_eq!(grasps, 10, "one grasp per close");
}

#[test]
fn lossy_bus_still_runs() {
    let mut cfg = cfg();
    cfg.mock.base.drop_rx = 0.05;
    cfg.mock.base.drop_tx = 0.05;
    let mut r = MockRobot::from_config(&cfg);
    let mut c = SimClock::default();
    r.configure(&mut c).unwrap();
    r.activate(&mut c).unwrap();
    drive(&mut r, &mut c, 100);
    let s = r.read(c.now()).unwrap();
    assert!(s.q[0] > 1.5, "x {}", s.q[0]);
    assert!(r.bus_mut().frames_dropped > 0);
}
