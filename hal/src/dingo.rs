//! The Dingo-O base over the Puma CAN protocol.
//!
//! * `configure` opens the transport. `activate` runs the Puma configuration sequence of
//!   `puma-can.md` §1.5 for all four drivers (clear power flag, position and speed
//!   reference, encoder lines, speed mode, P/I/D gains, each set then read back) and fails
//!   with a timeout naming the device and step if it does not finish in time.
//! * Every `write(now, twist)` checks the command against the limits, slews it within the
//!   acceleration limits, maps it through the mecanum inverse kinematics to wheel rad/s, then
//!   streams one `SPD_SET` per wheel (motor RPM, 16.16) and status read requests
//!   (speed, position, fault, power every tick; current/voltage/temperature in turn).
//! * Every `read(now)` drains the bus, decodes status, integrates wheel odometry and checks
//!   the watchdogs. Frames that do not decode, or come from unknown devices, are counted
//!   ([`DingoStats`]) and ignored.
//!
//! # Safety path (the Pumas are driven directly, bypassing the MCU's e-stop logic)
//!
//! * **Command watchdog**: no `write` for `command_timeout_s` → `read` itself streams
//!   decelerating set-points to zero and reports `command_stale`.
//! * **Faults** (a Puma fault bit, a power reset, a wheel's status stale, the bus failing) are
//!   *latched*: `read` and `write` return the error on every call, while the driver keeps
//!   streaming set-points that ramp the body twist to zero within the acceleration limits.
//!   `deactivate` (then `activate`) clears the latch.
//! * If the host stops sending altogether, only the Puma's own command timeout remains
//!   (unverified on hardware, `puma-can.md` §1.8).
//!
//! Why over 600 lines: one driver state machine (Puma configuration steps, streaming, status, fault
//! latching, lifecycle) whose parts share its private state.

use core::time::Duration;

use crate::can::{CanFrame, CanTransport, SocketCanTransport, TransportError};
use crate::config::DingoConfig;
use crate::error::{Error, ErrorKind};
use crate::mecanum::{Mecanum, Odometry};
use crate::puma::codec::{self, mode, reference, Faults, Msg, Value};
use crate::time::{Clock, Time};
use crate::traits::{
    Base, BaseState, BodyTwist, ErrorType, Lifecycle, LifecycleState, StateError, Transition,
};

/// Wheel names in the crate's wheel order.
pub const WHEEL_NAMES: [&str; 4] = ["front_left", "rear_left", "rear_right", "front_right"];

/// Steps of the Puma configuration sequence (§1.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConfigStep {
    /// Clear the power-on flag.
    ClearPower,
    /// Position reference = encoder.
    PosRef,
    /// Speed reference = quadrature encoder.
    SpdRef,
    /// Encoder lines.
    EncoderLines,
    /// Enter closed-loop speed mode.
    SpeedMode,
    /// P gain.
    GainP,
    /// I gain.
    GainI,
    /// D gain.
    GainD,
    /// Configured.
    Done,
}

/// Errors of the Dingo driver.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum DingoError {
    /// Wrong lifecycle state.
    #[error(transparent)]
    State(#[from] StateError),
    /// The bus failed.
    #[error("CAN bus: {0}")]
    Bus(#[from] TransportError),
    /// Opening the interface failed (raw OS error).
    #[error("cannot open CAN interface (os error {0})")]
    Open(i32),
    /// A Puma did not finish a configuration step in time.
    #[error("Puma device {device} ({wheel}): configuration step {step:?} timed out")]
    ConfigureTimeout {
        /// device number
        device: u8,
        /// wheel name
        wheel: &'static str,
        /// unfinished step
        step: ConfigStep,
    },
    /// No speed status from a wheel within `status_timeout_s`.
    #[error("Puma device {device} ({wheel}): no status for {age_ms} ms")]
    StatusTimeout {
        /// device number
        device: u8,
        /// wheel name
        wheel: &'static str,
        /// age of the newest status, ms
        age_ms: u64,
    },
    /// A Puma reported fault bits.
    #[error("Puma device {device} ({wheel}) fault: {faults}")]
    DeviceFault {
        /// device number
        device: u8,
        /// wheel name
        wheel: &'static str,
        /// fault bits
        faults: Faults,
    },
    /// A Puma lost its configuration (power flag set again).
    #[error("Puma device {device} ({wheel}) power reset; reactivate to reconfigure")]
    PowerReset {
        /// device number
        device: u8,
        /// wheel name
        wheel: &'static str,
    },
    /// A command component was non-finite or beyond its limit.
    #[error("base command {axis} = {value} outside ±{limit}")]
    OutOfRange {
        /// "vx", "vy" or "wz"
        axis: &'static str,
        /// commanded value
        value: f64,
        /// limit
        limit: f64,
    },
}

impl Error for DingoError {
    fn kind(&self) -> ErrorKind {
        match self {
            DingoError::State(e) => e.kind(),
            DingoError::Bus(_) | DingoError::Open(_) => ErrorKind::Bus,
            DingoError::ConfigureTimeout { .. } | DingoError::StatusTimeout { .. } => {
                ErrorKind::Timeout
            }
            DingoError::DeviceFault { .. } | DingoError::PowerReset { .. } => {
                ErrorKind::DeviceFault
            }
            DingoError::OutOfRange { .. } => ErrorKind::OutOfRange,
        }
    }
}

/// Driver parameters (from [`DingoConfig`]).
#[derive(Debug, Clone, PartialEq)]
pub struct DingoParams {
    /// Device numbers, wheel order FL, RL, RR, FR.
    pub devices: [u8; 4],
    /// Signed gear ratio (gear ratio × direction) per wheel.
    pub gear: [f64; 4],
    /// Encoder lines.
    pub encoder_lines: u16,
    /// Raw 16.16 speed gains P, I, D.
    pub gains_raw: [i32; 3],
    /// Kinematics.
    pub kin: Mecanum,
    /// Body velocity limits.
    pub max_velocity: [f64; 3],
    /// Body acceleration limits.
    pub max_acceleration: [f64; 3],
    /// Wheel deadband, rad/s.
    pub deadband: f64,
    /// Command watchdog.
    pub command_timeout: Duration,
    /// Status watchdog.
    pub status_timeout: Duration,
    /// Configuration sequence timeout.
    pub configure_timeout: Duration,
    /// Exchange period during transitions.
    pub transition_period: Duration,
}

impl DingoParams {
    /// From the validated configuration.
    pub fn from_config(c: &DingoConfig) -> Self {
        let w = [c.front_left, c.rear_left, c.rear_right, c.front_right];
        let gain = |g: f64| codec::fx16_from_f64(g).unwrap_or(0);
        DingoParams {
            devices: w.map(|w| w.device),
            gear: w.map(|w| c.gear_ratio * f64::from(w.direction)),
            encoder_lines: c.encoder_lines,
            gains_raw: c.speed_gains.map(gain),
            kin: Mecanum {
                r: c.wheel_radius_m,
                k: c.k_m,
            },
            max_velocity: c.max_velocity,
            max_acceleration: c.max_acceleration,
            deadband: c.deadband_rad_s,
            command_timeout: Duration::from_secs_f64(c.command_timeout_s),
            status_timeout: Duration::from_secs_f64(c.status_timeout_s),
            configure_timeout: Duration::from_secs_f64(c.configure_timeout_s),
            transition_period: Duration::from_secs_f64(c.transition_period_s),
        }
    }
}

/// Decoded status of one wheel's Puma.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelStatus {
    /// Motor speed, RPM.
    pub rpm: f64,
    /// Wheel speed, rad/s (URDF sign).
    pub wheel_rad_s: f64,
    /// Raw 16.16 motor revolutions (wraps).
    pub position_raw: i32,
    /// Motor current, A.
    pub current_a: f64,
    /// Bus voltage, V.
    pub bus_voltage_v: f64,
    /// Driver temperature, °C.
    pub temperature_c: f64,
    /// Fault bits.
    pub faults: Faults,
    /// Control mode.
    pub mode: u8,
    /// Power flag.
    pub power_flag: u8,
    /// Time of the newest speed status.
    pub last_speed: Time,
}

#[derive(Debug, Clone, Copy, Default)]
struct Cache {
    power: Option<u8>,
    mode: Option<u8>,
    pos_ref: Option<u8>,
    spd_ref: Option<u8>,
    enc_lines: Option<u16>,
    gains: [Option<i32>; 3],
    have_pos: bool,
    fresh_pos: bool,
}

/// Counters (monotonic).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DingoStats {
    /// Frames received.
    pub frames_rx: u64,
    /// Frames sent.
    pub frames_tx: u64,
    /// Frames that did not decode (corrupt, unknown message, foreign id).
    pub decode_errors: u64,
    /// Valid Puma frames from a device number that is not ours.
    pub unknown_device: u64,
    /// Frames the transmit queue refused.
    pub tx_full: u64,
    /// Times the command watchdog took over.
    pub watchdog_trips: u64,
}

type Opener<T> = Box<dyn FnMut() -> std::io::Result<T> + Send>;

/// The Dingo-O base driver over a [`CanTransport`].
pub struct DingoBase<T: CanTransport> {
    params: DingoParams,
    opener: Option<Opener<T>>,
    bus: Option<T>,
    state: LifecycleState,
    cache: [Cache; 4],
    status: [WheelStatus; 4],
    odom: Odometry,
    odom_prev_raw: [i32; 4],
    odom_init: bool,
    cmd: BodyTwist,
    out: BodyTwist,
    last_write: Time,
    last_stream: Time,
    stale: bool,
    latched: Option<DingoError>,
    rotate: u8,
    streamed: bool,
    stats: DingoStats,
}

impl<T: CanTransport> core::fmt::Debug for DingoBase<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("DingoBase")
            .field("state", &self.state)
            .field("pose", &self.odom.pose)
            .field("latched", &self.latched)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl DingoBase<SocketCanTransport> {
    /// A driver that opens the SocketCAN interface `ifname` at `configure`.
    pub fn socketcan(params: DingoParams, ifname: &str) -> Self {
        let name = ifname.to_owned();
        Self::with_opener(params, Box::new(move || SocketCanTransport::open(&name)))
    }
}

impl<T: CanTransport> DingoBase<T> {
    fn blank(params: DingoParams) -> Self {
        DingoBase {
            params,
            opener: None,
            bus: None,
            state: LifecycleState::Unconfigured,
            cache: [Cache::default(); 4],
            status: [WheelStatus::default(); 4],
            odom: Odometry::default(),
            odom_prev_raw: [0; 4],
            odom_init: false,
            cmd: BodyTwist::ZERO,
            out: BodyTwist::ZERO,
            last_write: Time::ZERO,
            last_stream: Time::ZERO,
            stale: false,
            latched: None,
            rotate: 0,
            streamed: false,
            stats: DingoStats::default(),
        }
    }

    /// A driver whose transport is opened by `opener` at `configure` (and dropped at shutdown).
    pub fn with_opener(params: DingoParams, opener: Opener<T>) -> Self {
        let mut d = Self::blank(params);
        d.opener = Some(opener);
        d
    }

    /// A driver over an already open transport (e.g. [`crate::puma::sim::MemBus`]).
    pub fn with_transport(params: DingoParams, transport: T) -> Self {
        let mut d = Self::blank(params);
        d.bus = Some(transport);
        d
    }

    /// Parameters.
    pub fn params(&self) -> &DingoParams {
        &self.params
    }
    /// Counters.
    pub fn stats(&self) -> DingoStats {
        self.stats
    }
    /// Decoded status per wheel (FL, RL, RR, FR).
    pub fn wheel_status(&self) -> &[WheelStatus; 4] {
        &self.status
    }
    /// The latched fault, if any.
    pub fn latched_fault(&self) -> Option<DingoError> {
        self.latched
    }
    /// The twist currently streamed (after limits, slew and stop path).
    pub fn output_twist(&self) -> BodyTwist {
        self.out
    }
    /// The state as of the last `read`, even while a fault is latched.
    pub fn last_state(&self) -> BaseState {
        self.make_state()
    }
    /// The transport (for inspection and, on simulated buses, fault injection).
    pub fn transport_mut(&mut self) -> Option<&mut T> {
        self.bus.as_mut()
    }
    /// The transport.
    pub fn transport(&self) -> Option<&T> {
        self.bus.as_ref()
    }
    /// Reset the odometry pose.
    pub fn set_pose(&mut self, pose: [f64; 3]) {
        self.odom.pose = pose;
    }

    fn wheel_of(&self, device: u8) -> Option<usize> {
        self.params.devices.iter().position(|&d| d == device)
    }

    fn send(&mut self, f: Result<CanFrame, codec::EncodeError>) -> Result<(), DingoError> {
        let Ok(f) = f else { return Ok(()) };
        let bus = self
            .bus
            .as_mut()
            .ok_or(StateError::NotActive { state: self.state })?;
        match bus.send(&f) {
            Ok(()) => {
                self.stats.frames_tx += 1;
                Ok(())
            }
            Err(TransportError::TxFull) => {
                self.stats.tx_full += 1;
                Ok(())
            }
            Err(e) => Err(DingoError::Bus(e)),
        }
    }

    /// Drain every pending frame into the caches.
    fn drain(&mut self, now: Time) -> Result<(), DingoError> {
        let Some(bus) = self.bus.as_mut() else {
            return Ok(());
        };
        bus.advance(now);
        // Bounded: at most this many frames per call, so a flooding bus cannot stall a tick.
        for _ in 0..1024 {
            let Some(bus) = self.bus.as_mut() else { break };
            let Some(frame) = bus.recv()? else { break };
            self.stats.frames_rx += 1;
            self.handle_frame(&frame, now);
        }
        Ok(())
    }

    fn handle_frame(&mut self, frame: &CanFrame, now: Time) {
        let f = match codec::decode(frame) {
            Ok(f) => f,
            Err(_) => {
                self.stats.decode_errors += 1;
                return;
            }
        };
        let Some(w) = self.wheel_of(f.device) else {
            self.stats.unknown_device += 1;
            return;
        };
        // DLC 0 is a request (ours looped back, or another host's): ignored like Clearpath.
        let Some(v) = f.value else { return };
        let g = self.params.gear[w];
        let c = &mut self.cache[w];
        let s = &mut self.status[w];
        match (f.msg, v) {
            (Msg::StatusPower, Value::U8(x)) => {
                c.power = Some(x);
                s.power_flag = x;
            }
            (Msg::StatusCmode, Value::U8(x)) => {
                c.mode = Some(x);
                s.mode = x;
            }
            (Msg::PosRef, Value::U8(x)) => c.pos_ref = Some(x),
            (Msg::SpdRef, Value::U8(x)) => c.spd_ref = Some(x),
            (Msg::CfgEncLines, Value::U16(x)) => c.enc_lines = Some(x),
            (Msg::SpdPc, Value::Fx16(x)) => c.gains[0] = Some(x),
            (Msg::SpdIc, Value::Fx16(x)) => c.gains[1] = Some(x),
            (Msg::SpdDc, Value::Fx16(x)) => c.gains[2] = Some(x),
            (Msg::StatusSpd, Value::Fx16(x)) => {
                s.rpm = codec::fx16_to_f64(x);
                s.wheel_rad_s = codec::rpm_to_wheel_rad_s(s.rpm, g);
                s.last_speed = now;
            }
            (Msg::StatusPos, Value::Fx16(x)) => {
                s.position_raw = x;
                c.have_pos = true;
                c.fresh_pos = true;
            }
            (Msg::StatusCurrent, Value::Fx8(x)) => s.current_a = codec::fx8_to_f64(x),
            (Msg::StatusVoltBus, Value::Fx8(x)) => s.bus_voltage_v = codec::fx8_to_f64(x),
            (Msg::StatusTemp, Value::Fx8(x)) => s.temperature_c = codec::fx8_to_f64(x),
            (Msg::StatusFault, Value::U8(x)) => s.faults = Faults(x),
            _ => {}
        }
    }

    fn step_done(&self, w: usize, step: ConfigStep) -> bool {
        let c = &self.cache[w];
        match step {
            ConfigStep::ClearPower => c.power == Some(0),
            ConfigStep::PosRef => c.pos_ref == Some(reference::ENCODER),
            ConfigStep::SpdRef => c.spd_ref == Some(reference::QUAD_ENCODER),
            ConfigStep::EncoderLines => c.enc_lines == Some(self.params.encoder_lines),
            ConfigStep::SpeedMode => c.mode == Some(mode::SPEED),
            ConfigStep::GainP => c.gains[0] == Some(self.params.gains_raw[0]),
            ConfigStep::GainI => c.gains[1] == Some(self.params.gains_raw[1]),
            ConfigStep::GainD => c.gains[2] == Some(self.params.gains_raw[2]),
            ConfigStep::Done => true,
        }
    }

    fn send_step(&mut self, w: usize, step: ConfigStep) -> Result<(), DingoError> {
        let d = self.params.devices[w];
        let g = self.params.gains_raw;
        let (set, read) = match step {
            ConfigStep::ClearPower => (
                codec::encode(d, Msg::StatusPower, Some(Value::U8(1))),
                Msg::StatusPower,
            ),
            ConfigStep::PosRef => (
                codec::encode(d, Msg::PosRef, Some(Value::U8(reference::ENCODER))),
                Msg::PosRef,
            ),
            ConfigStep::SpdRef => (
                codec::encode(d, Msg::SpdRef, Some(Value::U8(reference::QUAD_ENCODER))),
                Msg::SpdRef,
            ),
            ConfigStep::EncoderLines => (
                codec::encode(
                    d,
                    Msg::CfgEncLines,
                    Some(Value::U16(self.params.encoder_lines)),
                ),
                Msg::CfgEncLines,
            ),
            ConfigStep::SpeedMode => (codec::encode(d, Msg::SpdEn, None), Msg::StatusCmode),
            ConfigStep::GainP => (
                codec::encode(d, Msg::SpdPc, Some(Value::Fx16(g[0]))),
                Msg::SpdPc,
            ),
            ConfigStep::GainI => (
                codec::encode(d, Msg::SpdIc, Some(Value::Fx16(g[1]))),
                Msg::SpdIc,
            ),
            ConfigStep::GainD => (
                codec::encode(d, Msg::SpdDc, Some(Value::Fx16(g[2]))),
                Msg::SpdDc,
            ),
            ConfigStep::Done => return Ok(()),
        };
        self.send(set)?;
        self.send(codec::request(d, read))
    }

    fn next_step(s: ConfigStep) -> ConfigStep {
        use ConfigStep::*;
        match s {
            ClearPower => PosRef,
            PosRef => SpdRef,
            SpdRef => EncoderLines,
            EncoderLines => SpeedMode,
            SpeedMode => GainP,
            GainP => GainI,
            GainI => GainD,
            GainD | Done => Done,
        }
    }

    /// Run the configuration sequence on all four Pumas.
    fn configure_pumas(&mut self, clock: &mut dyn Clock) -> Result<(), DingoError> {
        self.cache = [Cache::default(); 4];
        let mut steps = [ConfigStep::ClearPower; 4];
        let deadline = clock.now() + self.params.configure_timeout;
        loop {
            let now = clock.now();
            self.drain(now)?;
            for w in 0..4 {
                while steps[w] != ConfigStep::Done && self.step_done(w, steps[w]) {
                    steps[w] = Self::next_step(steps[w]);
                }
            }
            if steps.iter().all(|s| *s == ConfigStep::Done) {
                return Ok(());
            }
            if now >= deadline {
                let w = steps
                    .iter()
                    .position(|s| *s != ConfigStep::Done)
                    .unwrap_or(0);
                return Err(DingoError::ConfigureTimeout {
                    device: self.params.devices[w],
                    wheel: WHEEL_NAMES[w],
                    step: steps[w],
                });
            }
            for (w, step) in steps.iter().enumerate() {
                self.send_step(w, *step)?;
            }
            if let Some(bus) = self.bus.as_mut() {
                bus.advance(now);
            }
            clock.sleep(self.params.transition_period);
        }
    }

    /// Slew `out` toward `target` within the acceleration limits over `dt`, then stream.
    fn stream(&mut self, now: Time, target: BodyTwist) -> Result<(), DingoError> {
        let dt = now.secs_since(self.last_stream).min(0.1);
        self.last_stream = now;
        let a = self.params.max_acceleration;
        let slew = |out: f64, tgt: f64, amax: f64| out + (tgt - out).clamp(-amax * dt, amax * dt);
        self.out = BodyTwist {
            vx: slew(self.out.vx, target.vx, a[0]),
            vy: slew(self.out.vy, target.vy, a[1]),
            wz: slew(self.out.wz, target.wz, a[2]),
        };
        let wheels = self.params.kin.inverse(self.out);
        for (w, omega) in wheels.iter().enumerate() {
            let omega = if omega.abs() < self.params.deadband {
                0.0
            } else {
                *omega
            };
            let rpm = codec::wheel_rad_s_to_rpm(omega, self.params.gear[w]);
            let d = self.params.devices[w];
            self.send(codec::speed_set(d, rpm))?;
        }
        self.request_status()?;
        if let Some(bus) = self.bus.as_mut() {
            bus.advance(now);
        }
        Ok(())
    }

    /// Status requests: the important ones every tick, the slow ones in turn.
    fn request_status(&mut self) -> Result<(), DingoError> {
        self.streamed = true;
        let slow =
            [Msg::StatusCurrent, Msg::StatusVoltBus, Msg::StatusTemp][usize::from(self.rotate % 3)];
        self.rotate = self.rotate.wrapping_add(1);
        for w in 0..4 {
            let d = self.params.devices[w];
            for m in [
                Msg::StatusSpd,
                Msg::StatusPos,
                Msg::StatusFault,
                Msg::StatusPower,
                slow,
            ] {
                self.send(codec::request(d, m))?;
            }
        }
        Ok(())
    }

    fn update_odometry(&mut self) {
        if !self.cache.iter().all(|c| c.have_pos) {
            return;
        }
        let raw: [i32; 4] = core::array::from_fn(|w| self.status[w].position_raw);
        if !self.odom_init {
            self.odom_prev_raw = raw;
            self.odom_init = true;
            return;
        }
        let dtheta: [f64; 4] = core::array::from_fn(|w| {
            let drev = codec::fx16_to_f64(raw[w].wrapping_sub(self.odom_prev_raw[w]));
            codec::rev_to_wheel_rad(drev, self.params.gear[w])
        });
        self.odom_prev_raw = raw;
        for c in &mut self.cache {
            c.fresh_pos = false;
        }
        self.odom.integrate(self.params.kin.forward(dtheta));
    }

    fn check_faults(&self, now: Time) -> Option<DingoError> {
        for w in 0..4 {
            let s = &self.status[w];
            let (device, wheel) = (self.params.devices[w], WHEEL_NAMES[w]);
            if !s.faults.is_clear() {
                return Some(DingoError::DeviceFault {
                    device,
                    wheel,
                    faults: s.faults,
                });
            }
            if s.power_flag != 0 {
                return Some(DingoError::PowerReset { device, wheel });
            }
            let age = now.saturating_since(s.last_speed);
            if age > self.params.status_timeout {
                return Some(DingoError::StatusTimeout {
                    device,
                    wheel,
                    age_ms: age.as_millis() as u64,
                });
            }
        }
        None
    }

    fn make_state(&self) -> BaseState {
        let w: [f64; 4] = core::array::from_fn(|i| self.status[i].wheel_rad_s);
        let stamp = self
            .status
            .iter()
            .map(|s| s.last_speed)
            .min()
            .unwrap_or(Time::ZERO);
        BaseState {
            pose: self.odom.pose,
            twist: self.params.kin.forward(w),
            stamp,
            command_stale: self.stale,
        }
    }

    fn latch(&mut self, e: DingoError) -> DingoError {
        if self.latched.is_none() {
            self.latched = Some(e);
        }
        self.latched.unwrap_or(e)
    }
}

impl<T: CanTransport> ErrorType for DingoBase<T> {
    type Error = DingoError;
}

impl<T: CanTransport> Lifecycle for DingoBase<T> {
    fn lifecycle_state(&self) -> LifecycleState {
        self.state
    }

    fn configure(&mut self, _clock: &mut dyn Clock) -> Result<(), DingoError> {
        let next = self.state.check(Transition::Configure)?;
        if self.bus.is_none() {
            if let Some(open) = self.opener.as_mut() {
                let t = open().map_err(|e| DingoError::Open(e.raw_os_error().unwrap_or(0)))?;
                self.bus = Some(t);
            } else {
                return Err(DingoError::Open(0));
            }
        }
        self.state = next;
        Ok(())
    }

    fn activate(&mut self, clock: &mut dyn Clock) -> Result<(), DingoError> {
        let next = self.state.check(Transition::Activate)?;
        self.latched = None;
        self.configure_pumas(clock)?;
        let now = clock.now();
        self.status = [WheelStatus {
            last_speed: now,
            ..Default::default()
        }; 4];
        self.odom_init = false;
        self.cmd = BodyTwist::ZERO;
        self.out = BodyTwist::ZERO;
        self.last_write = now;
        self.last_stream = now;
        self.stale = false;
        self.stream(now, BodyTwist::ZERO)?;
        self.state = next;
        Ok(())
    }

    fn deactivate(&mut self, clock: &mut dyn Clock) -> Result<(), DingoError> {
        let next = self.state.check(Transition::Deactivate)?;
        // Decelerate within the limits: the longest axis decides the time needed.
        let a = self.params.max_acceleration;
        let t_stop = (self.out.vx.abs() / a[0])
            .max(self.out.vy.abs() / a[1])
            .max(self.out.wz.abs() / a[2]);
        let deadline = clock.now() + Duration::from_secs_f64(t_stop + 0.5);
        let mut result = Ok(());
        while self.out != BodyTwist::ZERO && clock.now() < deadline {
            clock.sleep(self.params.transition_period);
            let now = clock.now();
            // A receive error is reported, but the ramp goes on: stopping needs only sends.
            if let Err(e) = self.drain(now) {
                result = result.and(Err(e));
            }
            if let Err(e) = self.stream(now, BodyTwist::ZERO) {
                result = result.and(Err(e));
                break;
            }
        }
        self.out = BodyTwist::ZERO;
        for w in 0..4 {
            let d = self.params.devices[w];
            let r = self
                .send(codec::speed_set(d, 0.0))
                .and_then(|_| self.send(codec::encode(d, Msg::SpdDis, None)));
            if result.is_ok() {
                result = r;
            }
        }
        if let Some(bus) = self.bus.as_mut() {
            bus.advance(clock.now());
        }
        self.latched = None;
        self.state = next;
        result
    }

    fn shutdown(&mut self, clock: &mut dyn Clock) -> Result<(), DingoError> {
        let next = self.state.check(Transition::Shutdown)?;
        let r = if self.state == LifecycleState::Active {
            self.deactivate(clock)
        } else {
            Ok(())
        };
        if self.opener.is_some() {
            self.bus = None;
        }
        self.state = next;
        r
    }
}

impl<T: CanTransport> Base for DingoBase<T> {
    fn read(&mut self, now: Time) -> Result<BaseState, DingoError> {
        self.state.check_active()?;
        if let Err(e) = self.drain(now) {
            return Err(self.latch(e));
        }
        self.update_odometry();
        if let Some(e) = self.check_faults(now) {
            self.latch(e);
        }
        let stale = now.saturating_since(self.last_write) > self.params.command_timeout;
        if stale && !self.stale {
            self.stats.watchdog_trips += 1;
        }
        self.stale = stale;
        let r = if stale || self.latched.is_some() {
            // The driver's own stop path: keep streaming, ramping to zero.
            self.stream(now, BodyTwist::ZERO)
        } else if !self.streamed {
            // No write since the last read: keep the status flowing anyway.
            let r = self.request_status();
            if let Some(bus) = self.bus.as_mut() {
                bus.advance(now);
            }
            r
        } else {
            Ok(())
        };
        self.streamed = false;
        if let Err(e) = r {
            return Err(self.latch(e));
        }
        match self.latched {
            Some(e) => Err(e),
            None => Ok(self.make_state()),
        }
    }

    fn write(&mut self, now: Time, cmd: BodyTwist) -> Result<(), DingoError> {
        self.state.check_active()?;
        let lim = self.params.max_velocity;
        let comps = [
            ("vx", cmd.vx, lim[0]),
            ("vy", cmd.vy, lim[1]),
            ("wz", cmd.wz, lim[2]),
        ];
        let mut bad = None;
        for (axis, value, limit) in comps {
            if !value.is_finite() || value.abs() > limit * 1.01 + 1e-9 {
                bad = Some(DingoError::OutOfRange { axis, value, limit });
                break;
            }
        }
        self.last_write = now;
        self.stale = false;
        self.cmd = match bad {
            Some(_) => BodyTwist::ZERO,
            None => BodyTwist {
                vx: cmd.vx.clamp(-lim[0], lim[0]),
                vy: cmd.vy.clamp(-lim[1], lim[1]),
                wz: cmd.wz.clamp(-lim[2], lim[2]),
            },
        };
        let target = if self.latched.is_some() {
            BodyTwist::ZERO
        } else {
            self.cmd
        };
        if let Err(e) = self.stream(now, target) {
            return Err(self.latch(e));
        }
        if let Some(e) = self.latched {
            return Err(e);
        }
        bad.map_or(Ok(()), Err)
    }
}
