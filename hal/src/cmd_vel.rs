//! The base through Clearpath's ROS 2 stack: body twist out as `geometry_msgs/Twist` on
//! `base.cmd_vel_topic`, `nav_msgs/Odometry` in from `base.odom_topic` (hal.toml). The
//! ROS 2 publisher/subscriber runs on the controller's non-RT ROS 2 thread
//! (`rgf_ros::hw`); this is the RT side, exchanging values with it through
//! lock-free SPSC queues ([`CmdVelLink`] is the non-RT end).
//!
//! Clearpath's twist_mux stops the robot after 0.25 s without `cmd_vel`; this driver also
//! limits and slews commands and, on a stale command, publishes a zero twist itself.
//! Activation waits (up to `dingo.configure_timeout_s`) for the first odometry.

use core::time::Duration;

use crate::config::DingoConfig;
use crate::error::{Error, ErrorKind};
use crate::spsc::{self, Rx, Tx};
use crate::time::{Clock, Time};
use crate::traits::{
    Base, BaseState, BodyTwist, ErrorType, Lifecycle, LifecycleState, StateError, Transition,
};

/// A twist to publish on `cmd_vel`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TwistMsg {
    /// Generation time.
    pub stamp: Time,
    /// `linear.x`, `linear.y`, `angular.z` (the other components are 0).
    pub twist: BodyTwist,
}

/// Odometry received from Clearpath's stack (`nav_msgs/Odometry`, planar part).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OdomMsg {
    /// Receive time (the shared clock).
    pub stamp: Time,
    /// `[x, y, yaw]`, yaw continuous (the non-RT side unwraps it).
    pub pose: [f64; 3],
    /// Body twist.
    pub twist: BodyTwist,
}

/// The non-RT end.
#[derive(Debug)]
pub struct CmdVelLink {
    twists: Rx<TwistMsg>,
    odom: Tx<OdomMsg>,
}

impl CmdVelLink {
    /// Next twist to publish.
    pub fn pop_twist(&mut self) -> Option<TwistMsg> {
        self.twists.dequeue()
    }
    /// Hand an odometry sample to the RT side (false if its queue is full).
    pub fn push_odom(&mut self, o: OdomMsg) -> bool {
        self.odom.enqueue(o).is_ok()
    }
}

/// Errors of the cmd_vel base.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CmdVelError {
    /// Wrong lifecycle state.
    #[error(transparent)]
    State(#[from] StateError),
    /// No odometry at activation.
    #[error("no odometry within {0:?} of activation")]
    NoOdom(Duration),
    /// No odometry.
    #[error("odometry stale for {age_ms} ms")]
    OdomTimeout {
        /// age, ms
        age_ms: u64,
    },
    /// Out-of-limit command.
    #[error("base command {axis} = {value} outside ±{limit}")]
    OutOfRange {
        /// axis
        axis: &'static str,
        /// value
        value: f64,
        /// limit
        limit: f64,
    },
}

impl Error for CmdVelError {
    fn kind(&self) -> ErrorKind {
        match self {
            CmdVelError::State(e) => e.kind(),
            CmdVelError::NoOdom(_) | CmdVelError::OdomTimeout { .. } => ErrorKind::Timeout,
            CmdVelError::OutOfRange { .. } => ErrorKind::OutOfRange,
        }
    }
}

/// The base over `cmd_vel`.
#[derive(Debug)]
pub struct CmdVelBase {
    max_velocity: [f64; 3],
    max_acceleration: [f64; 3],
    command_timeout: Duration,
    odom_timeout: Duration,
    activate_timeout: Duration,
    twists: Tx<TwistMsg>,
    odom: Rx<OdomMsg>,
    state: LifecycleState,
    last: Option<OdomMsg>,
    out: BodyTwist,
    last_write: Time,
    stale: bool,
    /// Twists the queue had no room for.
    pub twists_dropped: u64,
}

impl CmdVelBase {
    /// A driver with the Dingo's limits and timeouts, and the non-RT end of its queues.
    pub fn new(c: &DingoConfig) -> (Self, CmdVelLink) {
        let (tt, tr) = spsc::channel::<TwistMsg, 16>();
        let (ot, or) = spsc::channel::<OdomMsg, 16>();
        let b = CmdVelBase {
            max_velocity: c.max_velocity,
            max_acceleration: c.max_acceleration,
            command_timeout: Duration::from_secs_f64(c.command_timeout_s),
            odom_timeout: Duration::from_secs_f64(c.status_timeout_s),
            activate_timeout: Duration::from_secs_f64(c.configure_timeout_s),
            twists: tt,
            odom: or,
            state: LifecycleState::Unconfigured,
            last: None,
            out: BodyTwist::ZERO,
            last_write: Time::ZERO,
            stale: false,
            twists_dropped: 0,
        };
        (
            b,
            CmdVelLink {
                twists: tr,
                odom: ot,
            },
        )
    }

    fn publish(&mut self, now: Time, t: BodyTwist) {
        if self
            .twists
            .enqueue(TwistMsg {
                stamp: now,
                twist: t,
            })
            .is_err()
        {
            self.twists_dropped += 1;
        }
    }
}

impl ErrorType for CmdVelBase {
    type Error = CmdVelError;
}

impl Lifecycle for CmdVelBase {
    fn lifecycle_state(&self) -> LifecycleState {
        self.state
    }
    fn configure(&mut self, _c: &mut dyn Clock) -> Result<(), CmdVelError> {
        self.state = self.state.check(Transition::Configure)?;
        Ok(())
    }
    fn activate(&mut self, c: &mut dyn Clock) -> Result<(), CmdVelError> {
        let next = self.state.check(Transition::Activate)?;
        let deadline = c.now() + self.activate_timeout;
        loop {
            if let Some(o) = self.odom.latest() {
                self.last = Some(o);
            }
            if self
                .last
                .is_some_and(|o| c.now().saturating_since(o.stamp) <= self.odom_timeout)
            {
                break;
            }
            if c.now() >= deadline {
                return Err(CmdVelError::NoOdom(self.activate_timeout));
            }
            c.sleep(Duration::from_millis(5));
        }
        self.out = BodyTwist::ZERO;
        self.last_write = c.now();
        self.publish(c.now(), BodyTwist::ZERO);
        self.state = next;
        Ok(())
    }
    fn deactivate(&mut self, c: &mut dyn Clock) -> Result<(), CmdVelError> {
        let next = self.state.check(Transition::Deactivate)?;
        // Clearpath's controller applies its own acceleration limits to the zero twist.
        self.out = BodyTwist::ZERO;
        self.publish(c.now(), BodyTwist::ZERO);
        self.state = next;
        Ok(())
    }
    fn shutdown(&mut self, c: &mut dyn Clock) -> Result<(), CmdVelError> {
        let next = self.state.check(Transition::Shutdown)?;
        if self.state == LifecycleState::Active {
            self.publish(c.now(), BodyTwist::ZERO);
        }
        self.state = next;
        Ok(())
    }
}

impl Base for CmdVelBase {
    fn read(&mut self, now: Time) -> Result<BaseState, CmdVelError> {
        self.state.check_active()?;
        if let Some(o) = self.odom.latest() {
            self.last = Some(o);
        }
        let stale = now.saturating_since(self.last_write) > self.command_timeout;
        if stale && !self.stale {
            self.out = BodyTwist::ZERO;
            self.publish(now, BodyTwist::ZERO);
        }
        self.stale = stale;
        let o = self.last.unwrap_or_default();
        let age = now.saturating_since(o.stamp);
        if self.last.is_none() || age > self.odom_timeout {
            return Err(CmdVelError::OdomTimeout {
                age_ms: age.as_millis() as u64,
            });
        }
        Ok(BaseState {
            pose: o.pose,
            twist: o.twist,
            stamp: o.stamp,
            command_stale: stale,
        })
    }

    fn write(&mut self, now: Time, cmd: BodyTwist) -> Result<(), CmdVelError> {
        self.state.check_active()?;
        let lim = self.max_velocity;
        let mut bad = None;
        for (axis, value, limit) in [
            ("vx", cmd.vx, lim[0]),
            ("vy", cmd.vy, lim[1]),
            ("wz", cmd.wz, lim[2]),
        ] {
            if !value.is_finite() || value.abs() > limit * 1.01 + 1e-9 {
                bad = Some(CmdVelError::OutOfRange { axis, value, limit });
                break;
            }
        }
        let target = if bad.is_some() { BodyTwist::ZERO } else { cmd };
        let dt = now.secs_since(self.last_write).min(0.1);
        self.last_write = now;
        self.stale = false;
        let a = self.max_acceleration;
        let slew =
            |o: f64, t: f64, m: f64, l: f64| (o + (t - o).clamp(-m * dt, m * dt)).clamp(-l, l);
        self.out = BodyTwist {
            vx: slew(self.out.vx, target.vx, a[0], lim[0]),
            vy: slew(self.out.vy, target.vy, a[1], lim[1]),
            wz: slew(self.out.wz, target.wz, a[2], lim[2]),
        };
        let out = self.out;
        self.publish(now, out);
        bad.map_or(Ok(()), Err)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::SimClock;

    #[test]
    fn hands_twists_over_and_stops_when_stale() {
        let c = crate::config::tests::deployed();
        let (mut b, mut link) = CmdVelBase::new(&c.dingo);
        let mut clk = SimClock::default();
        assert_eq!(
            b.write(clk.now(), BodyTwist::ZERO).unwrap_err().kind(),
            ErrorKind::NotActive
        );
        b.configure(&mut clk).unwrap();
        // No odometry → activation fails after configure_timeout_s.
        let t0 = clk.now();
        assert_eq!(b.activate(&mut clk).unwrap_err().kind(), ErrorKind::Timeout);
        assert!(clk.now().secs_since(t0) >= c.dingo.configure_timeout_s);
        assert!(link.pop_twist().is_none());
        link.push_odom(OdomMsg {
            stamp: clk.now(),
            ..Default::default()
        });
        b.activate(&mut clk).unwrap();
        assert_eq!(link.pop_twist().unwrap().twist, BodyTwist::ZERO);
        // Odometry goes stale → timeout.
        clk.advance(Duration::from_millis(300));
        assert_eq!(b.read(clk.now()).unwrap_err().kind(), ErrorKind::Timeout);
        b.write(clk.now(), BodyTwist::ZERO).unwrap();
        let mut last = TwistMsg::default();
        for _ in 0..50 {
            clk.advance(Duration::from_millis(40));
            link.push_odom(OdomMsg {
                stamp: clk.now(),
                pose: [1.0, 2.0, 0.5],
                twist: BodyTwist::ZERO,
            });
            let s = b.read(clk.now()).unwrap();
            assert_eq!(s.pose, [1.0, 2.0, 0.5]);
            b.write(
                clk.now(),
                BodyTwist {
                    vx: 1.0,
                    vy: 0.0,
                    wz: 0.0,
                },
            )
            .unwrap();
            while let Some(t) = link.pop_twist() {
                // Slew: never more than a·dt between consecutive twists.
                assert!((t.twist.vx - last.twist.vx).abs() <= 1.0 * 0.04 + 1e-9);
                last = t;
            }
        }
        assert!((last.twist.vx - 1.0).abs() < 1e-9);
        assert_eq!(
            b.write(
                clk.now(),
                BodyTwist {
                    vx: 5.0,
                    vy: 0.0,
                    wz: 0.0
                }
            )
            .unwrap_err()
            .kind(),
            ErrorKind::OutOfRange
        );
        let _ = link.pop_twist();
        clk.advance(Duration::from_millis(300));
        link.push_odom(OdomMsg {
            stamp: clk.now(),
            ..Default::default()
        });
        assert!(b.read(clk.now()).unwrap().command_stale);
        assert_eq!(link.pop_twist().unwrap().twist, BodyTwist::ZERO);
    }
}
