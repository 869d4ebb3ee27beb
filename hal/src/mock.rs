//! The mock HAL: a simulated Dingo-O + Gen3 Lite built from the *real* drivers.
//!
//! * Base: [`DingoBase`] over a [`MemBus`] with four simulated Pumas (first-order lag,
//!   acceleration limit, speed noise, bus latency, frame loss), so faults travel through the
//!   real codec, watchdogs and stop path.
//! * Arm: [`KinovaArm`] whose non-RT end is a [`SimArm`], a simulated
//!   joint_trajectory_controller + arm (trajectory tracking with a position gain, first-order
//!   velocity lag, acceleration limit, measurement noise, latency both ways).
//! * Gripper: [`gripper::MockGripper`], the real [`crate::gripper::KortexGripper`] over a
//!   simulated `GripperActionController` and fingers that close on an object of a given width
//!   (`[mock.gripper]`).
//!
//! Time is simulated: pass any monotonic `now` (and a [`crate::SimClock`] to the lifecycle
//! calls); nothing sleeps. Everything random is seeded from `mock.seed`.
//!
//! ```
//! use rgf_hal::config::{HalConfig, ModelLimits};
//! use rgf_hal::{mock::MockRobot, Lifecycle, Robot, SimClock, Clock};
//! // The drivers' acceleration and position limits come from the robot model (robot.toml
//! // and its URDF); the controller derives them from the model it loaded.
//! let model = ModelLimits::dinova();
//! let cfg = HalConfig::load(concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/dinova/hal.toml"), &model).unwrap();
//! let mut robot = MockRobot::from_config(&cfg);
//! let mut clock = SimClock::default();
//! robot.configure(&mut clock).unwrap();
//! robot.activate(&mut clock).unwrap();
//! for _ in 0..25 {
//!     clock.advance(std::time::Duration::from_millis(40));
//!     let s = robot.read(clock.now()).unwrap();
//!     robot.write(clock.now(), &[0.2, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
//!     let _ = s.q;
//! }
//! robot.deactivate(&mut clock).unwrap();
//! ```

pub mod gripper;
mod truth;

pub use truth::TrueState;

use core::time::Duration;

use heapless::Deque;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::can::CanFrame;
use crate::config::{HalConfig, MockArmConfig, MockFaultConfig, MockFaultKind, MAX_MOCK_FAULTS};
use crate::dingo::{DingoBase, DingoParams};
use crate::kinova::{
    ArmCommandMsg, JointStateMsg, KinovaArm, KinovaLink, KinovaParams, Trajectory,
};
use crate::puma::sim::{gaussian, BusImpairments, MemBus, PumaBank, SimPumaParams};
use crate::time::{Clock, Time};
use crate::traits::{
    BaseArm, ErrorType, Lifecycle, LifecycleState, Robot, RobotState, ARM_DOF, ROBOT_DOF,
};

/// The mock base: the real Dingo driver over simulated Pumas.
pub type MockBase = DingoBase<MemBus>;

/// A fault to inject.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// Wheel `wheel` (0..4, FL, RL, RR, FR) reports fault bits (e.g. `Faults::OVER_CURRENT`).
    WheelFault {
        /// wheel index
        wheel: usize,
        /// fault bits
        bits: u8,
    },
    /// Wheel `wheel`'s Puma power-cycles (loses its configuration).
    WheelPowerReset {
        /// wheel index
        wheel: usize,
    },
    /// Wheel `wheel`'s Puma stops answering.
    WheelSilent {
        /// wheel index
        wheel: usize,
    },
    /// The arm stops answering (no more joint states; commands ignored).
    ArmSilent,
    /// A frame appears on the host's receive side (corrupt or unknown).
    Frame(CanFrame),
    /// The CAN bus goes off.
    BusOff,
    /// Undo every fault (bus on, devices answering, fault bits cleared).
    ClearAll,
}

/// A simulated Gen3 Lite behind ros2_kortex's joint_trajectory_controller.
#[derive(Debug)]
pub struct SimArm {
    link: KinovaLink,
    p: MockArmConfig,
    q: [f64; ARM_DOF],
    v: [f64; ARM_DOF],
    active: Option<Active>,
    pending: Deque<(Time, ArmCommandMsg), 32>,
    outbox: Deque<JointStateMsg, 64>,
    t: Time,
    next_pub: Time,
    rng: ChaCha8Rng,
    silent: bool,
}

#[derive(Debug)]
enum Active {
    Traj {
        start: Time,
        q0: [f64; ARM_DOF],
        v0: [f64; ARM_DOF],
        traj: Trajectory,
    },
    Vel([f64; ARM_DOF]),
}

impl SimArm {
    /// A simulated arm at `p.initial_positions`, serving `link`.
    pub fn new(link: KinovaLink, p: MockArmConfig, seed: u64) -> Self {
        let mut s = SimArm {
            link,
            q: p.initial_positions,
            v: [0.0; ARM_DOF],
            p,
            active: None,
            pending: Deque::new(),
            outbox: Deque::new(),
            t: Time::ZERO,
            next_pub: Time::ZERO,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0xA5A5_5A5A),
            silent: false,
        };
        // The state the ROS 2 side holds before the loop starts (no latency).
        let first = JointStateMsg {
            stamp: Time::ZERO,
            positions: s.q,
            velocities: s.v,
        };
        s.link.push_joint_state(first);
        s
    }
    /// True joint positions.
    pub fn positions(&self) -> [f64; ARM_DOF] {
        self.q
    }
    /// True joint velocities.
    pub fn velocities(&self) -> [f64; ARM_DOF] {
        self.v
    }
    /// Stop answering (`true`) or resume.
    pub fn set_silent(&mut self, s: bool) {
        self.silent = s;
    }

    /// Take the commands the RT side produced (the ROS 2 thread would publish them now).
    pub fn collect(&mut self, now: Time) {
        let at = now + Duration::from_secs_f64(self.p.latency_s);
        while let Some(c) = self.link.pop_command() {
            if !self.silent {
                let _ = self.pending.push_back((at, c));
            }
        }
    }

    fn publish(&mut self, t: Time) {
        let mut m = JointStateMsg {
            stamp: t + Duration::from_secs_f64(self.p.latency_s),
            ..Default::default()
        };
        for j in 0..ARM_DOF {
            m.positions[j] = self.q[j] + gaussian(&mut self.rng) * self.p.position_noise_rad;
            m.velocities[j] = self.v[j] + gaussian(&mut self.rng) * self.p.velocity_noise_rad_s;
        }
        if self.outbox.push_back(m).is_err() {
            let _ = self.outbox.pop_front();
            let _ = self.outbox.push_back(m);
        }
    }

    fn flush(&mut self, now: Time) {
        while let Some(m) = self.outbox.front() {
            if m.stamp > now {
                break;
            }
            let m = *m;
            let _ = self.outbox.pop_front();
            self.link.push_joint_state(m);
        }
    }

    fn desired(&self, t: Time) -> Option<([f64; ARM_DOF], [f64; ARM_DOF], bool)> {
        match &self.active {
            None => None,
            Some(Active::Vel(v)) => Some(([0.0; ARM_DOF], *v, false)),
            Some(Active::Traj {
                start,
                q0,
                v0,
                traj,
            }) => {
                let ts = t.secs_since(*start);
                let (mut pt, mut pq, mut pv) = (0.0, *q0, *v0);
                for p in &traj.points {
                    let tt = p.time_from_start.as_secs_f64();
                    if ts <= tt {
                        let a = if tt > pt { (ts - pt) / (tt - pt) } else { 1.0 };
                        let q = core::array::from_fn(|j| pq[j] + a * (p.positions[j] - pq[j]));
                        let v = core::array::from_fn(|j| pv[j] + a * (p.velocities[j] - pv[j]));
                        return Some((q, v, true));
                    }
                    (pt, pq, pv) = (tt, p.positions, p.velocities);
                }
                Some((pq, [0.0; ARM_DOF], true))
            }
        }
    }

    /// Advance the simulation to `now` (1 ms sub-steps).
    pub fn step(&mut self, now: Time) {
        while self.t < now {
            let h = now.saturating_since(self.t).min(Duration::from_millis(1));
            let t = self.t + h;
            while let Some((at, _)) = self.pending.front() {
                if *at > t {
                    break;
                }
                let Some((at, c)) = self.pending.pop_front() else {
                    break;
                };
                self.active = Some(match c {
                    ArmCommandMsg::Trajectory(traj) => {
                        // The JTC starts a new trajectory from the current desired state.
                        let (q0, v0) = match self.desired(at) {
                            Some((q, v, true)) => (q, v),
                            _ => (self.q, self.v),
                        };
                        Active::Traj {
                            start: at,
                            q0,
                            v0,
                            traj,
                        }
                    }
                    ArmCommandMsg::Velocity { velocities, .. } => Active::Vel(velocities),
                });
            }
            let dt = h.as_secs_f64();
            let target: [f64; ARM_DOF] = match self.desired(t) {
                None => [0.0; ARM_DOF],
                Some((_, v, false)) => v,
                Some((q, v, true)) => {
                    core::array::from_fn(|j| v[j] + self.p.position_gain * (q[j] - self.q[j]))
                }
            };
            let k = 1.0 - (-dt / self.p.tau_s).exp();
            for j in 0..ARM_DOF {
                let dv = ((target[j] - self.v[j]) * k)
                    .clamp(-self.p.max_acceleration * dt, self.p.max_acceleration * dt);
                let nv = self.v[j] + dv;
                self.q[j] += 0.5 * (self.v[j] + nv) * dt;
                self.v[j] = nv;
            }
            self.t = t;
            if t >= self.next_pub {
                self.next_pub = t + Duration::from_secs_f64(self.p.state_period_s);
                if !self.silent {
                    self.publish(t);
                }
            }
        }
        self.flush(now);
    }
}

/// The simulated robot: [`BaseArm`] of the real drivers, plus the simulated arm side.
#[derive(Debug)]
pub struct MockRobot {
    /// The composite of the real drivers (base over simulated Pumas).
    pub robot: BaseArm<MockBase, KinovaArm>,
    /// The simulated arm.
    pub arm_sim: SimArm,
    /// `[mock] faults`: injected by [`Robot::read`] when due (times from the first read).
    schedule: heapless::Vec<MockFaultConfig, MAX_MOCK_FAULTS>,
    /// Bit i: schedule entry i has fired.
    fired: u8,
    /// The first read's time.
    t0: Option<Time>,
    /// The simulated robot's true state ([`MockRobot::truth`]).
    truth: truth::Truth,
}

impl MockRobot {
    /// Build from a validated `hal.toml` (loaded with the robot model's limits,
    /// [`HalConfig::load`]).
    pub fn from_config(cfg: &HalConfig) -> Self {
        let m = &cfg.mock;
        let b = &m.base;
        let params = SimPumaParams {
            tau: b.tau_s,
            max_accel_rpm_s: b.max_accel_rpm_s,
            speed_noise_rpm: b.speed_noise_rpm,
            command_timeout: Duration::from_secs_f64(b.puma_command_timeout_s),
            push_period: (b.push_period_s > 0.0).then(|| Duration::from_secs_f64(b.push_period_s)),
            ..SimPumaParams::default()
        };
        let dp = DingoParams::from_config(&cfg.dingo);
        let bank = PumaBank::new(&dp.devices, params, m.seed);
        let imp = BusImpairments {
            latency: Duration::from_secs_f64(b.latency_s),
            drop_tx: b.drop_tx,
            drop_rx: b.drop_rx,
        };
        let bus = MemBus::new(bank, imp, m.seed);
        let base = DingoBase::with_transport(dp, bus);
        let (arm, link) = KinovaArm::new(KinovaParams::from_config(&cfg.kinova));
        MockRobot {
            robot: BaseArm::new(base, arm),
            arm_sim: SimArm::new(link, m.arm.clone(), m.seed),
            // Validated: at most MAX_MOCK_FAULTS entries (the rest would be dropped).
            schedule: m.faults.iter().take(MAX_MOCK_FAULTS).copied().collect(),
            fired: 0,
            t0: None,
            truth: truth::Truth::default(),
        }
    }

    /// Injects the scheduled faults that are due at `now`.
    fn scheduled_faults(&mut self, now: Time) {
        let t0 = *self.t0.get_or_insert(now);
        let t = now.secs_since(t0);
        for i in 0..self.schedule.len() {
            let f = self.schedule[i];
            if self.fired & (1 << i) != 0 || t < f.at_s {
                continue;
            }
            self.fired |= 1 << i;
            match f.kind {
                MockFaultKind::Panic => injected_panic(f.at_s),
                MockFaultKind::Hang => loop {
                    std::thread::sleep(Duration::from_secs(3600));
                },
                MockFaultKind::ArmSilent => self.inject(Fault::ArmSilent),
                MockFaultKind::BusOff => self.inject(Fault::BusOff),
            }
        }
    }

    /// The base driver.
    pub fn base(&self) -> &MockBase {
        &self.robot.base
    }
    /// The base driver (mutable).
    pub fn base_mut(&mut self) -> &mut MockBase {
        &mut self.robot.base
    }
    /// The simulated bus.
    pub fn bus_mut(&mut self) -> &mut MemBus {
        // with_transport always holds a bus.
        match self.robot.base.transport_mut() {
            Some(b) => b,
            None => unreachable_bus(),
        }
    }

    /// Inject a fault.
    pub fn inject(&mut self, f: Fault) {
        let devices = self.robot.base.params().devices;
        match f {
            Fault::WheelFault { wheel, bits } => {
                if let Some(d) = self.bus_mut().bank.device_mut(devices[wheel % 4]) {
                    d.inject_fault(bits);
                }
            }
            Fault::WheelPowerReset { wheel } => {
                if let Some(d) = self.bus_mut().bank.device_mut(devices[wheel % 4]) {
                    d.power_cycle();
                }
            }
            Fault::WheelSilent { wheel } => {
                if let Some(d) = self.bus_mut().bank.device_mut(devices[wheel % 4]) {
                    d.set_silent(true);
                }
            }
            Fault::ArmSilent => self.arm_sim.set_silent(true),
            Fault::Frame(frame) => self.bus_mut().inject_rx(frame),
            Fault::BusOff => self.bus_mut().set_bus_off(true),
            Fault::ClearAll => {
                self.arm_sim.set_silent(false);
                let bus = self.bus_mut();
                bus.set_bus_off(false);
                for d in &mut bus.bank.devices {
                    d.set_silent(false);
                    d.clear_faults();
                }
            }
        }
    }
}

#[cold]
fn injected_panic(at_s: f64) -> ! {
    panic!("mock HAL: injected panic at {at_s} s ([mock] faults)")
}

#[cold]
fn unreachable_bus() -> ! {
    // MockRobot is only built by from_config, which always gives the driver a bus.
    panic!("mock base has no bus")
}

impl ErrorType for MockRobot {
    type Error = <BaseArm<MockBase, KinovaArm> as ErrorType>::Error;
}

impl Lifecycle for MockRobot {
    fn lifecycle_state(&self) -> LifecycleState {
        self.robot.lifecycle_state()
    }
    fn configure(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        self.robot.configure(clock)
    }
    fn activate(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        self.arm_sim.step(clock.now());
        let r = self.robot.activate(clock);
        self.arm_sim.collect(clock.now());
        r
    }
    fn deactivate(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        let r = self.robot.deactivate(clock);
        self.arm_sim.collect(clock.now());
        self.arm_sim.step(clock.now());
        r
    }
    fn shutdown(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        let r = self.robot.shutdown(clock);
        self.arm_sim.collect(clock.now());
        r
    }
}

impl Robot for MockRobot {
    fn read(&mut self, now: Time) -> Result<RobotState, Self::Error> {
        if !self.schedule.is_empty() {
            self.scheduled_faults(now);
        }
        self.arm_sim.step(now);
        let state = self.robot.read(now);
        self.track_truth();
        state
    }
    fn write(&mut self, now: Time, qd: &[f64; ROBOT_DOF]) -> Result<(), Self::Error> {
        let r = self.robot.write(now, qd);
        self.arm_sim.collect(now);
        r
    }
}
