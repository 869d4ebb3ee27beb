//! The HAL traits: lifecycle, base, arm and the 9-DoF robot composite.
//!
//! # Lifecycle (ros2_control style)
//!
//! ```text
//!  Unconfigured ──configure──▶ Inactive ──activate──▶ Active ──(read/write cyclic)
//!        ▲                       ▲  │                   │
//!        │                       │  └─────shutdown──┐   │ deactivate
//!        │                       └──────────────────┼───┘
//!        └── (any) ────────────────────shutdown─────┴──▶ Finalized
//! ```
//!
//! * `configure` may allocate and open buses/queues; it does not move motors.
//! * `activate` enables the devices (for the Dingo: the Puma configuration sequence and speed
//!   mode). It may wait for replies, with time taken from the given [`Clock`].
//! * `read(now)` / `write(now, cmd)` are the cyclic calls: no allocation, bounded time, never
//!   block. Calling them when not `Active` is an [`ErrorKind::NotActive`] error.
//! * `deactivate` decelerates within the acceleration limits and disables the devices.
//! * `shutdown` deactivates if needed and releases everything; the driver is then finalized.
//!
//! Transitions from the wrong state are [`ErrorKind::InvalidTransition`] errors.

use crate::error::{Error, ErrorKind};
use crate::time::{Clock, Time};

/// Number of arm joints (Kinova Gen3 Lite).
pub const ARM_DOF: usize = 6;
/// Number of robot DoF: base_x, base_y, base_yaw, joint_1..joint_6.
pub const ROBOT_DOF: usize = 3 + ARM_DOF;

/// Lifecycle state of a driver.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LifecycleState {
    /// Constructed, nothing opened.
    Unconfigured,
    /// Configured (buses open), motors disabled.
    Inactive,
    /// Enabled; cyclic read/write allowed.
    Active,
    /// Shut down; no further transitions.
    Finalized,
}

/// A lifecycle transition.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    /// Unconfigured → Inactive.
    Configure,
    /// Inactive → Active.
    Activate,
    /// Active → Inactive.
    Deactivate,
    /// any (not Finalized) → Finalized.
    Shutdown,
}

impl LifecycleState {
    /// The state a transition leads to, or `None` if the transition is not allowed here.
    pub fn after(self, t: Transition) -> Option<LifecycleState> {
        use LifecycleState::*;
        match (self, t) {
            (Unconfigured, Transition::Configure) => Some(Inactive),
            (Inactive, Transition::Activate) => Some(Active),
            (Active, Transition::Deactivate) => Some(Inactive),
            (Finalized, Transition::Shutdown) => None,
            (_, Transition::Shutdown) => Some(Finalized),
            _ => None,
        }
    }
}

/// Error of a transition requested from the wrong state, or of a cyclic call while not
/// active. Every driver error type can be built from it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum StateError {
    /// The transition is not allowed from `from`.
    #[error("lifecycle: {op:?} is not allowed in state {from:?}")]
    InvalidTransition {
        /// current state
        from: LifecycleState,
        /// requested transition
        op: Transition,
    },
    /// A cyclic call was made in state `state`.
    #[error("cyclic read/write while {state:?} (activate first)")]
    NotActive {
        /// current state
        state: LifecycleState,
    },
}

impl Error for StateError {
    fn kind(&self) -> ErrorKind {
        match self {
            StateError::InvalidTransition { .. } => ErrorKind::InvalidTransition,
            StateError::NotActive { .. } => ErrorKind::NotActive,
        }
    }
}

impl LifecycleState {
    /// Check a transition and return the target state.
    pub fn check(self, t: Transition) -> Result<LifecycleState, StateError> {
        self.after(t)
            .ok_or(StateError::InvalidTransition { from: self, op: t })
    }
    /// Check that cyclic calls are allowed.
    pub fn check_active(self) -> Result<(), StateError> {
        if self == LifecycleState::Active {
            Ok(())
        } else {
            Err(StateError::NotActive { state: self })
        }
    }
}

/// The error type of a driver (embedded-hal style).
pub trait ErrorType {
    /// The driver's error.
    type Error: Error;
}

/// The lifecycle every driver has.
pub trait Lifecycle: ErrorType {
    /// Current lifecycle state.
    fn lifecycle_state(&self) -> LifecycleState;
    /// Unconfigured → Inactive: open buses and queues (may allocate).
    fn configure(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error>;
    /// Inactive → Active: enable the devices (may wait for replies, bounded by a timeout).
    fn activate(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error>;
    /// Active → Inactive: decelerate within the acceleration limits, then disable.
    fn deactivate(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error>;
    /// any → Finalized: deactivate if active, release everything.
    fn shutdown(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error>;
}

/// A planar body twist in the base frame: `vx` forward, `vy` left (m/s), `wz` counter-clockwise
/// (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyTwist {
    /// forward velocity, m/s
    pub vx: f64,
    /// leftward velocity, m/s
    pub vy: f64,
    /// yaw rate, rad/s
    pub wz: f64,
}

impl BodyTwist {
    /// Zero twist.
    pub const ZERO: BodyTwist = BodyTwist {
        vx: 0.0,
        vy: 0.0,
        wz: 0.0,
    };
    /// From `[vx, vy, wz]`.
    pub fn from_array(a: [f64; 3]) -> Self {
        BodyTwist {
            vx: a[0],
            vy: a[1],
            wz: a[2],
        }
    }
    /// As `[vx, vy, wz]`.
    pub fn to_array(self) -> [f64; 3] {
        [self.vx, self.vy, self.wz]
    }
    /// All components finite.
    pub fn is_finite(&self) -> bool {
        self.vx.is_finite() && self.vy.is_finite() && self.wz.is_finite()
    }
}

/// What a base reports each tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BaseState {
    /// Odometry pose `[x, y, yaw]` in the odometry (world) frame: m, m, rad. Yaw is continuous
    /// (not wrapped), so it can be used directly as the `base_yaw` joint.
    pub pose: [f64; 3],
    /// Measured twist in the base frame.
    pub twist: BodyTwist,
    /// Time of the newest measurement that went into this state.
    pub stamp: Time,
    /// True while the driver's own command watchdog holds the base stopped (no fresh `write`).
    pub command_stale: bool,
}

/// A base: body twist in, odometry pose and twist out.
pub trait Base: Lifecycle {
    /// Read the newest state (drains the bus; never blocks).
    fn read(&mut self, now: Time) -> Result<BaseState, Self::Error>;
    /// Command a body twist (base frame). Out-of-limit or non-finite commands are errors.
    fn write(&mut self, now: Time, cmd: BodyTwist) -> Result<(), Self::Error>;
}

/// What an arm reports each tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ArmState {
    /// Joint positions, rad.
    pub positions: [f64; ARM_DOF],
    /// Joint velocities, rad/s.
    pub velocities: [f64; ARM_DOF],
    /// Time the measurement was received.
    pub stamp: Time,
}

/// Joint velocity command for the arm, rad/s.
pub type ArmCommand = [f64; ARM_DOF];

/// An arm: joint velocities in, joint positions and velocities out.
pub trait Arm: Lifecycle {
    /// Read the newest joint state (never blocks).
    fn read(&mut self, now: Time) -> Result<ArmState, Self::Error>;
    /// Command joint velocities (rad/s).
    fn write(&mut self, now: Time, cmd: &ArmCommand) -> Result<(), Self::Error>;
}

/// A gripper command. Positions are the fraction of the stroke, `0` = open … `1` = closed:
/// the Kortex API's own gripper convention (`GRIPPER_POSITION`, finger value 0..1), which
/// the Gen3 Lite's ros2_kortex driver scales to its finger joint's angle
/// (`gripper.closed_position_rad` in hal.toml). Not metres of finger gap: the gap depends on
/// the finger geometry and is the simulator's business ([`crate::mock::gripper`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GripperCommand {
    /// Target position, 0 (open) ..= 1 (closed).
    pub position: f64,
    /// Largest effort, 0 ..= 1 of the gripper's rated effort.
    pub max_effort: f64,
}

/// What a gripper reports each tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GripperState {
    /// Measured position, 0 (open) ..= 1 (closed).
    pub position: f64,
    /// The position last commanded (the measured one before the first command).
    pub target: f64,
    /// True while a command is being executed (sent and not finished).
    pub moving: bool,
    /// True while the fingers hold an object: they stalled closing, short of the target.
    pub held: bool,
    /// Time of the newest position measurement.
    pub stamp: Time,
}

/// A gripper: position and effort in, position and "holding an object" out.
///
/// `command` starts a motion and returns at once (never blocks); repeating the current
/// command is a no-op, so it may be called every tick. `read` reports the state, or the
/// latched fault (a goal the device aborted or refused, a device that stopped answering):
/// after a fault `held` is false (what the hand held must be treated as dropped) until
/// the driver is deactivated and activated again.
pub trait Gripper: Lifecycle {
    /// Read the newest state (never blocks).
    fn read(&mut self, now: Time) -> Result<GripperState, Self::Error>;
    /// Command a position with a largest effort. Non-finite or out-of-range values are
    /// errors, and nothing is sent.
    fn command(&mut self, now: Time, cmd: GripperCommand) -> Result<(), Self::Error>;
    /// Stop the running motion: the fingers stay where they are (an object already held
    /// stays held). A no-op when nothing runs; never blocks.
    fn stop(&mut self, now: Time) -> Result<(), Self::Error>;
}

/// The controller's 9-DoF state, in the order base_x, base_y, base_yaw, joint_1..joint_6.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotState {
    /// Positions: base odometry pose in the world frame (m, m, rad), then arm joints (rad).
    pub q: [f64; ROBOT_DOF],
    /// Velocities: world-frame base velocities (m/s, m/s, rad/s), then arm joints (rad/s).
    pub qd: [f64; ROBOT_DOF],
    /// The older of the base and arm stamps.
    pub stamp: Time,
}

/// The 9-DoF robot the controller drives.
pub trait Robot: Lifecycle {
    /// Read base and arm into the 9-DoF state.
    fn read(&mut self, now: Time) -> Result<RobotState, Self::Error>;
    /// Command the 9 joint velocities (base part in the world frame; see [`BaseArm`]).
    fn write(&mut self, now: Time, qd: &[f64; ROBOT_DOF]) -> Result<(), Self::Error>;
}

/// Error of the composite robot: which part failed, and why.
#[derive(Debug, thiserror::Error)]
pub enum RobotError<BE, AE> {
    /// The base failed.
    #[error("base: {0}")]
    Base(BE),
    /// The arm failed.
    #[error("arm: {0}")]
    Arm(AE),
    /// The arm failed to activate, and the base, already active, failed to deactivate
    /// after it: it may not have stopped.
    #[error("arm: {arm}; then the base, deactivating after it: {base}")]
    Rollback {
        /// Why the arm did not activate.
        arm: AE,
        /// Why the base did not deactivate.
        base: BE,
    },
    /// The composite itself is in the wrong lifecycle state.
    #[error(transparent)]
    State(#[from] StateError),
}

impl<BE: Error, AE: Error> Error for RobotError<BE, AE> {
    fn kind(&self) -> ErrorKind {
        match self {
            RobotError::Base(e) => e.kind(),
            RobotError::Arm(e) => e.kind(),
            // The base that may still move is what the caller must act on.
            RobotError::Rollback { base, .. } => base.kind(),
            RobotError::State(e) => e.kind(),
        }
    }
}

/// World-frame base joint velocities `[ẋ, ẏ, ψ̇]` → body twist, at yaw `psi`:
/// `vx = cosψ·ẋ + sinψ·ẏ`, `vy = −sinψ·ẋ + cosψ·ẏ`, `wz = ψ̇`.
pub fn world_to_body(qd_world: [f64; 3], psi: f64) -> BodyTwist {
    let (s, c) = psi.sin_cos();
    BodyTwist {
        vx: c * qd_world[0] + s * qd_world[1],
        vy: -s * qd_world[0] + c * qd_world[1],
        wz: qd_world[2],
    }
}

/// Body twist → world-frame base joint velocities at yaw `psi` (inverse of [`world_to_body`]).
pub fn body_to_world(t: BodyTwist, psi: f64) -> [f64; 3] {
    let (s, c) = psi.sin_cos();
    [c * t.vx - s * t.vy, s * t.vx + c * t.vy, t.wz]
}

/// A robot made of a [`Base`] and an [`Arm`].
///
/// The base joints `base_x, base_y, base_yaw` are the base's odometry pose in the world
/// (odometry) frame, so their velocities are world-frame velocities. `write` converts the
/// world-frame command `[ẋ, ẏ, ψ̇]` into the body twist with the yaw of the latest `read`
/// ([`world_to_body`]); `read` converts the measured body twist back with the same yaw.
/// Call `read` before `write` in each tick (the controller's loop does).
#[derive(Debug)]
pub struct BaseArm<B, A> {
    /// The base.
    pub base: B,
    /// The arm.
    pub arm: A,
    state: LifecycleState,
    yaw: f64,
}

impl<B: Base, A: Arm> BaseArm<B, A> {
    /// Compose a base and an arm (both unconfigured).
    pub fn new(base: B, arm: A) -> Self {
        BaseArm {
            base,
            arm,
            state: LifecycleState::Unconfigured,
            yaw: 0.0,
        }
    }
    /// The yaw used for the world↔body conversion (from the latest read).
    pub fn yaw(&self) -> f64 {
        self.yaw
    }
}

impl<B: Base, A: Arm> ErrorType for BaseArm<B, A> {
    type Error = RobotError<B::Error, A::Error>;
}

impl<B: Base, A: Arm> Lifecycle for BaseArm<B, A> {
    fn lifecycle_state(&self) -> LifecycleState {
        self.state
    }
    fn configure(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        let next = self.state.check(Transition::Configure)?;
        self.base.configure(clock).map_err(RobotError::Base)?;
        self.arm.configure(clock).map_err(RobotError::Arm)?;
        self.state = next;
        Ok(())
    }
    fn activate(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        let next = self.state.check(Transition::Activate)?;
        self.base.activate(clock).map_err(RobotError::Base)?;
        if let Err(arm) = self.arm.activate(clock) {
            // The base is active: stop it again, and say if that failed too.
            return Err(match self.base.deactivate(clock) {
                Ok(()) => RobotError::Arm(arm),
                Err(base) => RobotError::Rollback { arm, base },
            });
        }
        self.state = next;
        Ok(())
    }
    fn deactivate(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        let next = self.state.check(Transition::Deactivate)?;
        let b = self.base.deactivate(clock);
        let a = self.arm.deactivate(clock);
        self.state = next;
        b.map_err(RobotError::Base)?;
        a.map_err(RobotError::Arm)
    }
    fn shutdown(&mut self, clock: &mut dyn Clock) -> Result<(), Self::Error> {
        let next = self.state.check(Transition::Shutdown)?;
        let b = self.base.shutdown(clock);
        let a = self.arm.shutdown(clock);
        self.state = next;
        b.map_err(RobotError::Base)?;
        a.map_err(RobotError::Arm)
    }
}

impl<B: Base, A: Arm> Robot for BaseArm<B, A> {
    fn read(&mut self, now: Time) -> Result<RobotState, Self::Error> {
        self.state.check_active()?;
        let b = self.base.read(now).map_err(RobotError::Base)?;
        let a = self.arm.read(now).map_err(RobotError::Arm)?;
        self.yaw = b.pose[2];
        let vw = body_to_world(b.twist, self.yaw);
        let mut s = RobotState {
            stamp: b.stamp.min(a.stamp),
            ..Default::default()
        };
        s.q[..3].copy_from_slice(&b.pose);
        s.qd[..3].copy_from_slice(&vw);
        s.q[3..].copy_from_slice(&a.positions);
        s.qd[3..].copy_from_slice(&a.velocities);
        Ok(s)
    }
    fn write(&mut self, now: Time, qd: &[f64; ROBOT_DOF]) -> Result<(), Self::Error> {
        self.state.check_active()?;
        let twist = world_to_body([qd[0], qd[1], qd[2]], self.yaw);
        let mut arm = [0.0; ARM_DOF];
        arm.copy_from_slice(&qd[3..]);
        // Both parts are always commanded, so a failing base still lets the arm stop.
        let b = self.base.write(now, twist);
        let a = self.arm.write(now, &arm);
        b.map_err(RobotError::Base)?;
        a.map_err(RobotError::Arm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::SimClock;

    /// A part whose activate and deactivate fail as told.
    struct Part {
        state: LifecycleState,
        fail_activate: bool,
        fail_deactivate: bool,
    }

    impl Part {
        fn new(fail_activate: bool, fail_deactivate: bool) -> Self {
            let state = LifecycleState::Inactive;
            Self {
                state,
                fail_activate,
                fail_deactivate,
            }
        }
        fn go(&mut self, fail: bool, kind: ErrorKind, to: LifecycleState) -> Result<(), Fail> {
            if fail {
                return Err(Fail(kind));
            }
            self.state = to;
            Ok(())
        }
    }

    #[derive(Debug, thiserror::Error)]
    #[error("{0:?}")]
    struct Fail(ErrorKind);

    impl Error for Fail {
        fn kind(&self) -> ErrorKind {
            self.0
        }
    }

    impl ErrorType for Part {
        type Error = Fail;
    }

    impl Lifecycle for Part {
        fn lifecycle_state(&self) -> LifecycleState {
            self.state
        }
        fn configure(&mut self, _: &mut dyn Clock) -> Result<(), Fail> {
            Ok(())
        }
        fn activate(&mut self, _: &mut dyn Clock) -> Result<(), Fail> {
            self.go(
                self.fail_activate,
                ErrorKind::Timeout,
                LifecycleState::Active,
            )
        }
        fn deactivate(&mut self, _: &mut dyn Clock) -> Result<(), Fail> {
            self.go(
                self.fail_deactivate,
                ErrorKind::Bus,
                LifecycleState::Inactive,
            )
        }
        fn shutdown(&mut self, _: &mut dyn Clock) -> Result<(), Fail> {
            Ok(())
        }
    }

    impl Base for Part {
        fn read(&mut self, _: Time) -> Result<BaseState, Fail> {
            Ok(BaseState::default())
        }
        fn write(&mut self, _: Time, _: BodyTwist) -> Result<(), Fail> {
            Ok(())
        }
    }

    impl Arm for Part {
        fn read(&mut self, _: Time) -> Result<ArmState, Fail> {
            Ok(ArmState::default())
        }
        fn write(&mut self, _: Time, _: &ArmCommand) -> Result<(), Fail> {
            Ok(())
        }
    }

    /// An arm that does not activate leaves the base deactivated again; if the base fails
    /// that too, both errors come back and the kind is the base's (it may still move).
    #[test]
    fn a_failed_arm_activation_deactivates_the_base_and_reports_both_failures() {
        let mut c = SimClock::default();
        let mut r = BaseArm::new(Part::new(false, false), Part::new(true, false));
        r.configure(&mut c).unwrap();
        let e = r.activate(&mut c).unwrap_err();
        assert!(
            matches!(e, RobotError::Arm(Fail(ErrorKind::Timeout))),
            "{e}"
        );
        assert_eq!(r.base.lifecycle_state(), LifecycleState::Inactive);
        assert_eq!(r.lifecycle_state(), LifecycleState::Inactive);
        // The base fails to deactivate as well: not lost.
        let mut r = BaseArm::new(Part::new(false, true), Part::new(true, false));
        r.configure(&mut c).unwrap();
        let e = r.activate(&mut c).unwrap_err();
        assert!(matches!(e, RobotError::Rollback { .. }), "{e}");
        assert_eq!(e.kind(), ErrorKind::Bus);
        assert_eq!(
            e.to_string(),
            "arm: Timeout; then the base, deactivating after it: Bus"
        );
        assert_eq!(r.base.lifecycle_state(), LifecycleState::Active);
    }

    #[test]
    fn transitions() {
        use LifecycleState::*;
        assert_eq!(Unconfigured.after(Transition::Configure), Some(Inactive));
        assert_eq!(Unconfigured.after(Transition::Activate), None);
        assert_eq!(Inactive.after(Transition::Activate), Some(Active));
        assert_eq!(Active.after(Transition::Configure), None);
        assert_eq!(Active.after(Transition::Shutdown), Some(Finalized));
        assert_eq!(Finalized.after(Transition::Shutdown), None);
        assert_eq!(
            Inactive.check_active().unwrap_err().kind(),
            ErrorKind::NotActive
        );
        assert_eq!(
            Active.check(Transition::Activate).unwrap_err().kind(),
            ErrorKind::InvalidTransition
        );
    }

    #[test]
    fn world_body_round_trip_and_known_values() {
        // At yaw 90°, moving world +y is moving body +x.
        let t = world_to_body([0.0, 1.0, 0.3], core::f64::consts::FRAC_PI_2);
        assert!((t.vx - 1.0).abs() < 1e-12 && t.vy.abs() < 1e-12 && t.wz == 0.3);
        // At yaw 90°, body +y (left) is world −x.
        let w = body_to_world(
            BodyTwist {
                vx: 0.0,
                vy: 1.0,
                wz: 0.0,
            },
            core::f64::consts::FRAC_PI_2,
        );
        assert!((w[0] + 1.0).abs() < 1e-12 && w[1].abs() < 1e-12);
        for k in 0..50 {
            let psi = -7.0 + 0.29 * k as f64;
            let v = [0.3 * k as f64 - 2.0, 1.1 - 0.05 * k as f64, 0.2];
            let back = body_to_world(world_to_body(v, psi), psi);
            for i in 0..3 {
                assert!((back[i] - v[i]).abs() < 1e-12);
            }
        }
    }
}
