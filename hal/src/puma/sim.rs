//! Simulated Puma motor drivers and an in-memory CAN bus.
//!
//! [`SimPuma`] answers like the real device as far as the spec tells (`puma-can.md` §1):
//! DLC-0 frames are read requests answered with the same id; set frames change the cached
//! value without a reply; `SPD_EN` enters speed mode; the power flag is set at power-on and
//! cleared by writing 1. What the spec leaves open is a documented assumption here:
//!
//! * **Command timeout** (the real firmware's behaviour is unverified): in speed mode, if no
//!   `SPD_SET` arrives for `command_timeout`, the target speed becomes 0 and the
//!   communication fault bit (0x10) is set until the next `SPD_SET`.
//! * **Motor model**: motor speed follows the set-point with a first-order lag `tau`, its
//!   change limited to `max_accel_rpm_s`; position integrates speed and is reported
//!   quantized to the quadrature count (4 × encoder lines per revolution).
//! * **Status push**: optional (`push_period`), as the real firmware apparently pushes status.
//!
//! [`MemBus`] is a [`CanTransport`] carrying frames between a host and a [`PumaBank`], with
//! latency, random frame loss, injected frames (corruption) and bus-off. Everything is
//! seeded (ChaCha8) so a run is reproducible. No allocation after construction.

use core::time::Duration;

use heapless::Deque;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::codec::{self, mode, Faults, Msg, Value};
use crate::can::{CanFrame, CanTransport, TransportError};
use crate::time::Time;

/// Parameters of a simulated Puma.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimPumaParams {
    /// First-order lag of the motor speed, s.
    pub tau: f64,
    /// Largest change of motor speed, RPM/s.
    pub max_accel_rpm_s: f64,
    /// Standard deviation of the reported speed noise, RPM.
    pub speed_noise_rpm: f64,
    /// The device's own command timeout in speed mode.
    pub command_timeout: Duration,
    /// If set, push the status frames unsolicited with this period.
    pub push_period: Option<Duration>,
    /// Reported bus voltage, V.
    pub bus_voltage: f64,
    /// Reported temperature, °C.
    pub temperature: f64,
}

impl Default for SimPumaParams {
    fn default() -> Self {
        SimPumaParams {
            tau: 0.05,
            max_accel_rpm_s: 30_000.0,
            speed_noise_rpm: 0.0,
            command_timeout: Duration::from_millis(500),
            push_period: None,
            bus_voltage: 24.5,
            temperature: 35.0,
        }
    }
}

/// One simulated Puma.
#[derive(Debug, Clone)]
pub struct SimPuma {
    /// Device number.
    pub device: u8,
    /// Parameters.
    pub params: SimPumaParams,
    power_flag: u8,
    mode: u8,
    pos_ref: u8,
    spd_ref: u8,
    enc_lines: u16,
    gains: [i32; 3],
    setpoint_raw: i32,
    rpm: f64,
    rev: f64,
    accel: f64,
    faults: u8,
    injected_faults: u8,
    last_cmd: Time,
    t: Time,
    next_push: Time,
    silent: bool,
    /// Frames received for this device.
    pub frames_rx: u64,
}

impl SimPuma {
    /// A device at power-on: voltage mode, power flag set, configuration at firmware defaults.
    pub fn new(device: u8, params: SimPumaParams) -> Self {
        SimPuma {
            device,
            params,
            power_flag: 1,
            mode: mode::VOLTAGE,
            pos_ref: 0xFF,
            spd_ref: 0xFF,
            enc_lines: 1,
            gains: [0; 3],
            setpoint_raw: 0,
            rpm: 0.0,
            rev: 0.0,
            accel: 0.0,
            faults: 0,
            injected_faults: 0,
            last_cmd: Time::ZERO,
            t: Time::ZERO,
            next_push: Time::ZERO,
            silent: false,
            frames_rx: 0,
        }
    }

    /// Motor speed, RPM (true, without noise).
    pub fn rpm(&self) -> f64 {
        self.rpm
    }
    /// Motor position, revolutions (true, unquantized).
    pub fn revolutions(&self) -> f64 {
        self.rev
    }
    /// Current speed set-point, RPM.
    pub fn setpoint_rpm(&self) -> f64 {
        codec::fx16_to_f64(self.setpoint_raw)
    }
    /// Active control mode.
    pub fn mode(&self) -> u8 {
        self.mode
    }
    /// Fault bits currently reported.
    pub fn faults(&self) -> Faults {
        Faults(self.faults | self.injected_faults)
    }
    /// Whether the speed loop is enabled and would drive the motor.
    pub fn driving(&self) -> bool {
        self.mode == mode::SPEED && self.faults().is_clear()
    }
    /// Inject fault bits (e.g. [`Faults::OVER_CURRENT`]); the motor stops driving.
    pub fn inject_fault(&mut self, bits: u8) {
        self.injected_faults |= bits;
    }
    /// Clear injected faults.
    pub fn clear_faults(&mut self) {
        self.injected_faults = 0;
        self.faults = 0;
    }
    /// Power-cycle: configuration lost, power flag set, voltage mode.
    pub fn power_cycle(&mut self) {
        let (dev, p, t) = (self.device, self.params, self.t);
        *self = SimPuma::new(dev, p);
        self.t = t;
        self.last_cmd = t;
    }
    /// Stop answering (and stop reacting to frames) when `true`.
    pub fn set_silent(&mut self, silent: bool) {
        self.silent = silent;
    }

    fn reply(&self, msg: Msg, rng: &mut ChaCha8Rng) -> Option<Value> {
        let v = match msg {
            Msg::SpdSet => Value::Fx16(self.setpoint_raw),
            Msg::SpdPc => Value::Fx16(self.gains[0]),
            Msg::SpdIc => Value::Fx16(self.gains[1]),
            Msg::SpdDc => Value::Fx16(self.gains[2]),
            Msg::SpdRef => Value::U8(self.spd_ref),
            Msg::PosRef => Value::U8(self.pos_ref),
            Msg::CfgEncLines => Value::U16(self.enc_lines),
            Msg::StatusPower => Value::U8(self.power_flag),
            Msg::StatusCmode => Value::U8(self.mode),
            Msg::StatusFault => Value::U8(self.faults | self.injected_faults),
            Msg::StatusLimit => Value::U8(0),
            Msg::StatusSpd => {
                let noise = gaussian(rng) * self.params.speed_noise_rpm;
                Value::Fx16(codec::fx16_from_f64(self.rpm + noise).unwrap_or(0))
            }
            Msg::StatusPos => {
                let counts = f64::from(self.enc_lines.max(1)) * 4.0;
                let q = (self.rev * counts).floor() / counts;
                // The 16.16 position wraps like the firmware's int32 counter.
                Value::Fx16((q * 65536.0).rem_euclid(4_294_967_296.0) as u32 as i32)
            }
            Msg::StatusCurrent => Value::Fx8(codec::fx8_from_f64(self.current()).unwrap_or(0)),
            Msg::StatusVoltBus => {
                Value::Fx8(codec::fx8_from_f64(self.params.bus_voltage).unwrap_or(0))
            }
            Msg::StatusTemp => {
                Value::Fx8(codec::fx8_from_f64(self.params.temperature).unwrap_or(0))
            }
            Msg::StatusVoltOut => Value::I16((self.duty() * 32767.0) as i16),
            Msg::StatusVout => {
                Value::Fx8(codec::fx8_from_f64(self.duty() * self.params.bus_voltage).unwrap_or(0))
            }
            Msg::StatusAnalog => Value::Fx8(0),
            _ => return None,
        };
        Some(v)
    }

    fn current(&self) -> f64 {
        // A plausible brushed-motor model: friction plus acceleration torque, in A.
        let friction = if self.rpm.abs() > 1.0 {
            0.4 * self.rpm.signum()
        } else {
            0.0
        };
        friction + self.accel * 2e-4
    }

    fn duty(&self) -> f64 {
        (self.rpm / 6000.0).clamp(-1.0, 1.0)
    }

    /// Process one frame addressed to anyone; replies go to `out`.
    pub fn handle(
        &mut self,
        frame: &CanFrame,
        now: Time,
        rng: &mut ChaCha8Rng,
        out: &mut impl FnMut(CanFrame),
    ) {
        let Ok(f) = codec::decode(frame) else { return };
        if (f.device != self.device && f.device != 0) || self.silent {
            return;
        }
        self.frames_rx += 1;
        match f.value {
            None if f.msg.payload_kind().is_empty() => match f.msg {
                Msg::SpdEn => {
                    self.mode = mode::SPEED;
                    self.last_cmd = now;
                }
                Msg::SpdDis | Msg::VoltDis | Msg::PosDis | Msg::IctrlDis => {
                    self.mode = mode::VOLTAGE;
                    self.setpoint_raw = 0;
                }
                Msg::VoltEn => self.mode = mode::VOLTAGE,
                Msg::PosEn => self.mode = mode::POSITION,
                Msg::IctrlEn => self.mode = mode::CURRENT,
                _ => {}
            },
            None => {
                if f.device == self.device {
                    if let Some(v) = self.reply(f.msg, rng) {
                        if let Ok(r) = codec::encode(self.device, f.msg, Some(v)) {
                            out(r);
                        }
                    }
                }
            }
            Some(v) => match (f.msg, v) {
                (Msg::SpdSet, Value::Fx16(raw)) => {
                    self.setpoint_raw = raw;
                    self.last_cmd = now;
                    self.faults &= !Faults::COMMUNICATION;
                }
                (Msg::SpdPc, Value::Fx16(raw)) => self.gains[0] = raw,
                (Msg::SpdIc, Value::Fx16(raw)) => self.gains[1] = raw,
                (Msg::SpdDc, Value::Fx16(raw)) => self.gains[2] = raw,
                (Msg::SpdRef, Value::U8(x)) => self.spd_ref = x,
                (Msg::PosRef, Value::U8(x)) => self.pos_ref = x,
                (Msg::CfgEncLines, Value::U16(x)) => self.enc_lines = x,
                (Msg::StatusPower, Value::U8(x)) if x != 0 => self.power_flag = 0,
                _ => {}
            },
        }
    }

    /// Advance the motor to `now`; pushes status frames to `out` if configured.
    pub fn step(&mut self, now: Time, rng: &mut ChaCha8Rng, out: &mut impl FnMut(CanFrame)) {
        let dt = now.secs_since(self.t);
        if dt > 0.0 {
            if self.mode == mode::SPEED
                && now.saturating_since(self.last_cmd) > self.params.command_timeout
            {
                self.faults |= Faults::COMMUNICATION;
                self.setpoint_raw = 0;
            }
            let target = if self.driving() {
                codec::fx16_to_f64(self.setpoint_raw)
            } else {
                0.0
            };
            let lag = target + (self.rpm - target) * (-dt / self.params.tau.max(1e-6)).exp();
            let max_dv = self.params.max_accel_rpm_s * dt;
            let new = self.rpm + (lag - self.rpm).clamp(-max_dv, max_dv);
            self.rev += 0.5 * (self.rpm + new) * dt / 60.0;
            self.accel = (new - self.rpm) / dt;
            self.rpm = new;
            self.t = now;
        }
        if let Some(p) = self.params.push_period {
            if !self.silent && now >= self.next_push && !p.is_zero() {
                self.next_push = now + p;
                for m in [
                    Msg::StatusSpd,
                    Msg::StatusPos,
                    Msg::StatusCurrent,
                    Msg::StatusVoltBus,
                    Msg::StatusTemp,
                    Msg::StatusFault,
                    Msg::StatusCmode,
                    Msg::StatusPower,
                ] {
                    if let Some(v) = self.reply(m, rng) {
                        if let Ok(r) = codec::encode(self.device, m, Some(v)) {
                            out(r);
                        }
                    }
                }
            }
        }
    }
}

/// Standard normal sample (Box–Muller).
pub fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (core::f64::consts::TAU * u2).cos()
}

/// Several simulated Pumas on one bus, with a seeded random source.
#[derive(Debug, Clone)]
pub struct PumaBank {
    /// The devices.
    pub devices: Vec<SimPuma>,
    rng: ChaCha8Rng,
}

impl PumaBank {
    /// Devices with the given numbers, all with `params`; `seed` for noise.
    pub fn new(device_ids: &[u8], params: SimPumaParams, seed: u64) -> Self {
        PumaBank {
            devices: device_ids
                .iter()
                .map(|&d| SimPuma::new(d, params))
                .collect(),
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
    /// The device with number `id`.
    pub fn device_mut(&mut self, id: u8) -> Option<&mut SimPuma> {
        self.devices.iter_mut().find(|d| d.device == id)
    }
    /// The device with number `id`.
    pub fn device(&self, id: u8) -> Option<&SimPuma> {
        self.devices.iter().find(|d| d.device == id)
    }
    /// Deliver a frame to every device.
    pub fn handle(&mut self, frame: &CanFrame, now: Time, out: &mut impl FnMut(CanFrame)) {
        for d in &mut self.devices {
            d.handle(frame, now, &mut self.rng, out);
        }
    }
    /// Step every device to `now`.
    pub fn step(&mut self, now: Time, out: &mut impl FnMut(CanFrame)) {
        for d in &mut self.devices {
            d.step(now, &mut self.rng, out);
        }
    }
}

/// Fault/impairment settings of a [`MemBus`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BusImpairments {
    /// One-way latency device → host.
    pub latency: Duration,
    /// Probability that a host → device frame is lost.
    pub drop_tx: f64,
    /// Probability that a device → host frame is lost.
    pub drop_rx: f64,
}

const TX_CAP: usize = 128;
const RX_CAP: usize = 512;

/// In-memory CAN bus: host side implements [`CanTransport`], device side is a [`PumaBank`].
#[derive(Debug)]
pub struct MemBus {
    /// The simulated devices (public for fault injection and inspection).
    pub bank: PumaBank,
    /// Impairments.
    pub impair: BusImpairments,
    tx: Deque<CanFrame, TX_CAP>,
    rx: Deque<(Time, CanFrame), RX_CAP>,
    now: Time,
    bus_off: bool,
    rng: ChaCha8Rng,
    rng_tx: ChaCha8Rng,
    /// Frames lost to `drop_tx`/`drop_rx` or to a full queue.
    pub frames_dropped: u64,
    /// Frames sent by the host.
    pub frames_sent: u64,
}

impl MemBus {
    /// A bus to `bank`; `seed` drives frame loss.
    pub fn new(bank: PumaBank, impair: BusImpairments, seed: u64) -> Self {
        MemBus {
            bank,
            impair,
            tx: Deque::new(),
            rx: Deque::new(),
            now: Time::ZERO,
            bus_off: false,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x9E37_79B9_7F4A_7C15),
            rng_tx: ChaCha8Rng::seed_from_u64(seed ^ 0x2545_F491_4F6C_DD1D),
            frames_dropped: 0,
            frames_sent: 0,
        }
    }
    /// Switch the bus off (`true`) or back on.
    pub fn set_bus_off(&mut self, off: bool) {
        self.bus_off = off;
        if off {
            self.tx.clear();
            self.rx.clear();
        }
    }
    /// Put an arbitrary frame (corrupt, unknown) on the host's receive side, now.
    pub fn inject_rx(&mut self, frame: CanFrame) {
        if self.rx.push_back((self.now, frame)).is_err() {
            self.frames_dropped += 1;
        }
    }
    /// The bus's current time.
    pub fn now(&self) -> Time {
        self.now
    }
}

impl CanTransport for MemBus {
    fn send(&mut self, frame: &CanFrame) -> Result<(), TransportError> {
        if self.bus_off {
            return Err(TransportError::BusOff);
        }
        self.frames_sent += 1;
        self.tx
            .push_back(*frame)
            .map_err(|_| TransportError::TxFull)
    }

    fn recv(&mut self) -> Result<Option<CanFrame>, TransportError> {
        if self.bus_off {
            return Err(TransportError::BusOff);
        }
        match self.rx.front() {
            Some((t, _)) if *t <= self.now => Ok(self.rx.pop_front().map(|(_, f)| f)),
            _ => Ok(None),
        }
    }

    fn advance(&mut self, now: Time) {
        if now > self.now {
            self.now = now;
        }
        let now = self.now;
        let deliver = now + self.impair.latency;
        let MemBus {
            bank,
            tx,
            rx,
            rng,
            rng_tx,
            impair,
            frames_dropped,
            bus_off,
            ..
        } = self;
        let drop_rx = impair.drop_rx;
        let drop_tx = impair.drop_tx;
        let dropped = core::cell::Cell::new(0u64);
        let mut out = |f: CanFrame| {
            let lost = *bus_off || (drop_rx > 0.0 && rng.random::<f64>() < drop_rx);
            if lost || rx.push_back((deliver, f)).is_err() {
                dropped.set(dropped.get() + 1);
            }
        };
        bank.step(now, &mut out);
        while let Some(f) = tx.pop_front() {
            if drop_tx > 0.0 && rng_tx.random::<f64>() < drop_tx {
                dropped.set(dropped.get() + 1);
                continue;
            }
            bank.handle(&f, now, &mut out);
        }
        *frames_dropped += dropped.get();
    }
}
