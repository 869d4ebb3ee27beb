//! The operator's safety inputs on the RT side: e-stop, heartbeat, the arm's fault state,
//! pause and resume. The bridge hands them over through the loop's input queue
//! ([`super::Input::Operator`]); an asserted input *halts* the controller: the ramp to zero
//! at the acceleration limits (the loop's stop ramp, [`crate::fabrics::decelerate`]), then
//! zero, resumable. Releasing an input does not resume (ISO 13850: a reset is not a
//! restart); [`OperatorCommand::Resume`] does, when nothing is still asserted.
//!
//! Every halt is recorded (fixed capacity, allocation-free): its cause, when it was
//! asserted (loop clock, as received by the bridge), when the command reached zero, and the
//! bound the acceleration-limited ramp gives from the command at that moment.

use rgf_hal::{Time, ROBOT_DOF};

/// What the operator side sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OperatorCommand {
    /// The e-stop's state (`true` = asserted), as last received.
    Estop(bool),
    /// A heartbeat of the operator station arrived.
    Heartbeat,
    /// The arm's fault state (`true` = in fault), as last received.
    ArmFault(bool),
    /// Stop (ramp to zero) and hold until resumed.
    Pause,
    /// Move again (refused while an input is asserted).
    Resume,
}

/// Why the controller is halted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HaltCause {
    /// The e-stop was asserted.
    Estop,
    /// No heartbeat for `[operator] heartbeat_timeout_s`.
    HeartbeatLost,
    /// The arm reported a fault.
    ArmFault,
    /// An operator called the pause service.
    Pause,
}

impl HaltCause {
    /// The input that caused it, as named in `hal.toml` `[operator]`.
    pub fn input(self) -> &'static str {
        match self {
            HaltCause::Estop => "estop_topic",
            HaltCause::HeartbeatLost => "heartbeat_topic",
            HaltCause::ArmFault => "arm_fault_topic",
            HaltCause::Pause => "pause_service",
        }
    }
}

impl core::fmt::Display for HaltCause {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            HaltCause::Estop => "e-stop",
            HaltCause::HeartbeatLost => "heartbeat lost",
            HaltCause::ArmFault => "arm fault",
            HaltCause::Pause => "paused by the operator",
        })
    }
}

/// One operator stop.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct HaltRecord {
    /// Why.
    pub cause: HaltCause,
    /// The input (its `hal.toml` key).
    pub input: &'static str,
    /// When it was asserted (loop clock, s).
    pub asserted_at_s: f64,
    /// From assertion to a zero command (s); null while still ramping.
    pub to_zero_s: Option<f64>,
    /// The acceleration-limited ramp from the command at assertion: max over DoF of
    /// |v| / a (s). The loop ramps one tick at a time, so `to_zero_s` ≤ this + one period
    /// + the wait for the next tick.
    pub ramp_bound_s: f64,
    /// Largest |command| at assertion (rad/s or m/s, per DoF).
    pub speed_at_assertion: f64,
    /// From assertion to the resume (s); null if never resumed.
    pub resumed_after_s: Option<f64>,
}

/// How many halts are recorded (later ones are counted only).
pub const MAX_HALT_RECORDS: usize = 16;

/// The operator inputs' state.
#[derive(Debug, Clone)]
pub struct OperatorGate {
    heartbeat_timeout_s: Option<f64>,
    estop: bool,
    arm_fault: bool,
    heartbeat_lost: bool,
    last_heartbeat: Option<Time>,
    /// The active halt (index into `records`, or the unrecorded one).
    halt: Option<(HaltCause, Time)>,
    current: Option<usize>,
    records: heapless::Vec<HaltRecord, MAX_HALT_RECORDS>,
    /// Halts beyond [`MAX_HALT_RECORDS`].
    pub unrecorded: u64,
    /// Resume requests refused because an input was still asserted.
    pub resumes_refused: u64,
    /// Subgoals dropped while halted.
    pub halted_subgoals: u64,
}

impl OperatorGate {
    /// A gate; `heartbeat_timeout_s`: `None` = no heartbeat required.
    pub fn new(heartbeat_timeout_s: Option<f64>) -> Self {
        Self {
            heartbeat_timeout_s,
            estop: false,
            arm_fault: false,
            heartbeat_lost: false,
            last_heartbeat: None,
            halt: None,
            current: None,
            records: heapless::Vec::new(),
            unrecorded: 0,
            resumes_refused: 0,
            halted_subgoals: 0,
        }
    }

    /// Why halted, if halted. With a heartbeat required, the controller also waits for
    /// the first one (not a stop: nothing moved yet, so it is not recorded, and the first
    /// heartbeat ends the wait without a resume).
    pub fn halted(&self) -> Option<HaltCause> {
        self.halt.map(|(c, _)| c).or(self.waiting_for_heartbeat())
    }

    fn waiting_for_heartbeat(&self) -> Option<HaltCause> {
        (self.heartbeat_timeout_s.is_some() && self.last_heartbeat.is_none())
            .then_some(HaltCause::HeartbeatLost)
    }

    /// Whether an input is asserted now (a resume would be refused).
    pub fn asserted(&self) -> Option<HaltCause> {
        if self.estop {
            Some(HaltCause::Estop)
        } else if self.arm_fault {
            Some(HaltCause::ArmFault)
        } else if self.heartbeat_lost {
            Some(HaltCause::HeartbeatLost)
        } else {
            self.waiting_for_heartbeat()
        }
    }

    /// The recorded halts.
    pub fn records(&self) -> &[HaltRecord] {
        &self.records
    }

    /// Applies one command received at `at`; `cmd` is the current command and `accel`
    /// the acceleration limits (for the ramp bound). Returns whether a resume happened.
    pub fn apply(
        &mut self,
        at: Time,
        c: OperatorCommand,
        cmd: &[f64; ROBOT_DOF],
        accel: &[f64; ROBOT_DOF],
    ) -> bool {
        match c {
            OperatorCommand::Estop(on) => {
                self.estop = on;
                if on {
                    self.trigger(HaltCause::Estop, at, cmd, accel);
                }
            }
            OperatorCommand::ArmFault(on) => {
                self.arm_fault = on;
                if on {
                    self.trigger(HaltCause::ArmFault, at, cmd, accel);
                }
            }
            OperatorCommand::Heartbeat => {
                self.last_heartbeat = Some(at);
                self.heartbeat_lost = false;
            }
            OperatorCommand::Pause => self.trigger(HaltCause::Pause, at, cmd, accel),
            OperatorCommand::Resume => {
                if self.asserted().is_some() {
                    self.resumes_refused += 1;
                    return false;
                }
                if let Some((_, t0)) = self.halt.take() {
                    if let Some(r) = self.current.take().and_then(|i| self.records.get_mut(i)) {
                        r.resumed_after_s = Some(at.secs_since(t0));
                    }
                }
                return true;
            }
        }
        false
    }

    /// Per tick, before the command: the heartbeat's age.
    pub fn check(&mut self, now: Time, cmd: &[f64; ROBOT_DOF], accel: &[f64; ROBOT_DOF]) {
        let (Some(timeout), Some(last)) = (self.heartbeat_timeout_s, self.last_heartbeat) else {
            return;
        };
        if !self.heartbeat_lost && now.secs_since(last) > timeout {
            self.heartbeat_lost = true;
            self.trigger(HaltCause::HeartbeatLost, now, cmd, accel);
        }
    }

    /// Per tick, after the command: records when a halt's ramp reached zero.
    pub fn after_command(&mut self, now: Time, cmd: &[f64; ROBOT_DOF]) {
        let Some((_, t0)) = self.halt else {
            return;
        };
        if cmd.iter().all(|v| *v == 0.0) {
            if let Some(r) = self.current.and_then(|i| self.records.get_mut(i)) {
                r.to_zero_s.get_or_insert(now.secs_since(t0));
            }
        }
    }

    fn trigger(
        &mut self,
        cause: HaltCause,
        at: Time,
        cmd: &[f64; ROBOT_DOF],
        accel: &[f64; ROBOT_DOF],
    ) {
        if self.halt.is_some() {
            return;
        }
        self.halt = Some((cause, at));
        let ramp = cmd
            .iter()
            .zip(accel)
            .map(|(v, a)| if *a > 0.0 { v.abs() / a } else { 0.0 })
            .fold(0.0, f64::max);
        let rec = HaltRecord {
            cause,
            input: cause.input(),
            asserted_at_s: at.as_secs_f64(),
            to_zero_s: cmd.iter().all(|v| *v == 0.0).then_some(0.0),
            ramp_bound_s: ramp,
            speed_at_assertion: cmd.iter().fold(0.0, |m, v| m.max(v.abs())),
            resumed_after_s: None,
        };
        self.current = match self.records.push(rec) {
            Ok(()) => Some(self.records.len() - 1),
            Err(_) => {
                self.unrecorded += 1;
                None
            }
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: [f64; ROBOT_DOF] = [1.0; ROBOT_DOF];

    fn t(s: f64) -> Time {
        Time::from_secs_f64(s)
    }

    #[test]
    fn estop_halts_and_release_alone_does_not_resume() {
        let mut g = OperatorGate::new(None);
        let mut cmd = [0.0; ROBOT_DOF];
        cmd[0] = 0.5;
        g.apply(t(1.0), OperatorCommand::Estop(true), &cmd, &A);
        assert_eq!(g.halted(), Some(HaltCause::Estop));
        assert!(!g.apply(t(1.1), OperatorCommand::Resume, &cmd, &A));
        assert_eq!(g.resumes_refused, 1);
        g.apply(t(1.2), OperatorCommand::Estop(false), &cmd, &A);
        assert_eq!(
            g.halted(),
            Some(HaltCause::Estop),
            "release is not a resume"
        );
        g.after_command(t(1.6), &[0.0; ROBOT_DOF]);
        assert!(g.apply(t(2.0), OperatorCommand::Resume, &cmd, &A));
        assert_eq!(g.halted(), None);
        let r = g.records()[0];
        assert_eq!(r.cause, HaltCause::Estop);
        assert!((r.ramp_bound_s - 0.5).abs() < 1e-12);
        assert!((r.to_zero_s.unwrap() - 0.6).abs() < 1e-9);
        assert!((r.resumed_after_s.unwrap() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn heartbeat_lost_halts_after_the_timeout_only() {
        let mut g = OperatorGate::new(Some(0.5));
        let z = [0.0; ROBOT_DOF];
        g.check(t(0.0), &z, &A);
        g.apply(t(0.3), OperatorCommand::Heartbeat, &z, &A);
        g.check(t(0.7), &z, &A);
        assert_eq!(g.halted(), None);
        g.check(t(0.81), &z, &A);
        assert_eq!(g.halted(), Some(HaltCause::HeartbeatLost));
        assert!(!g.apply(t(0.9), OperatorCommand::Resume, &z, &A));
        g.apply(t(1.0), OperatorCommand::Heartbeat, &z, &A);
        assert!(g.apply(t(1.1), OperatorCommand::Resume, &z, &A));
    }

    #[test]
    fn before_the_first_heartbeat_the_robot_waits_without_a_stop_record() {
        let mut g = OperatorGate::new(Some(0.5));
        let z = [0.0; ROBOT_DOF];
        g.check(t(10.0), &z, &A);
        assert_eq!(g.halted(), Some(HaltCause::HeartbeatLost));
        assert!(!g.apply(t(10.1), OperatorCommand::Resume, &z, &A));
        g.apply(t(10.2), OperatorCommand::Heartbeat, &z, &A);
        g.check(t(10.3), &z, &A);
        assert_eq!(g.halted(), None);
        assert!(g.records().is_empty());
        assert_eq!(OperatorGate::new(None).halted(), None);
    }

    #[test]
    fn arm_fault_and_pause_halt_the_first_cause_is_kept() {
        let mut g = OperatorGate::new(None);
        let z = [0.0; ROBOT_DOF];
        g.apply(t(1.0), OperatorCommand::Pause, &z, &A);
        g.apply(t(1.1), OperatorCommand::ArmFault(true), &z, &A);
        assert_eq!(g.halted(), Some(HaltCause::Pause));
        assert!(!g.apply(t(1.2), OperatorCommand::Resume, &z, &A));
        g.apply(t(1.3), OperatorCommand::ArmFault(false), &z, &A);
        assert!(g.apply(t(1.4), OperatorCommand::Resume, &z, &A));
        g.apply(t(2.0), OperatorCommand::ArmFault(true), &z, &A);
        assert_eq!(g.halted(), Some(HaltCause::ArmFault));
        assert_eq!(g.records().len(), 2);
    }
}
