//! Explicit time. The HAL never reads a clock by itself in the cyclic path: `read(now)` and
//! `write(now, ..)` receive the time, and blocking lifecycle transitions receive a [`Clock`].

use core::time::Duration;

/// A point on a monotonic time line, as the duration since the clock's epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Time(Duration);

impl Time {
    /// The epoch.
    pub const ZERO: Time = Time(Duration::ZERO);

    /// From a duration since the epoch.
    pub const fn from_duration(d: Duration) -> Self {
        Time(d)
    }
    /// From nanoseconds since the epoch.
    pub const fn from_nanos(ns: u64) -> Self {
        Time(Duration::from_nanos(ns))
    }
    /// From milliseconds since the epoch.
    pub const fn from_millis(ms: u64) -> Self {
        Time(Duration::from_millis(ms))
    }
    /// From seconds since the epoch (negative or non-finite values saturate to 0).
    pub fn from_secs_f64(s: f64) -> Self {
        if s.is_finite() && s > 0.0 {
            Time(Duration::from_secs_f64(s))
        } else {
            Time::ZERO
        }
    }
    /// Seconds since the epoch.
    pub fn as_secs_f64(self) -> f64 {
        self.0.as_secs_f64()
    }
    /// Duration since the epoch.
    pub const fn as_duration(self) -> Duration {
        self.0
    }
    /// `self - earlier`, or zero if `earlier` is later.
    pub fn saturating_since(self, earlier: Time) -> Duration {
        self.0.saturating_sub(earlier.0)
    }
    /// `self - earlier` in seconds, zero if `earlier` is later.
    pub fn secs_since(self, earlier: Time) -> f64 {
        self.saturating_since(earlier).as_secs_f64()
    }
}

impl core::ops::Add<Duration> for Time {
    type Output = Time;
    fn add(self, rhs: Duration) -> Time {
        Time(self.0.saturating_add(rhs))
    }
}

impl core::ops::AddAssign<Duration> for Time {
    fn add_assign(&mut self, rhs: Duration) {
        self.0 = self.0.saturating_add(rhs);
    }
}

/// A time source that can also wait. Used by lifecycle transitions that have to exchange
/// frames with devices over several milliseconds (configure the Pumas, decelerate).
pub trait Clock {
    /// The current time.
    fn now(&self) -> Time;
    /// Wait until `t` (returns at once if `t` has passed). A simulated clock jumps to `t`.
    fn sleep_until(&mut self, t: Time);
    /// Wait for `d`.
    fn sleep(&mut self, d: Duration) {
        let t = self.now() + d;
        self.sleep_until(t);
    }
}

/// The wall clock: `std::time::Instant` (CLOCK_MONOTONIC on Linux) since construction.
#[derive(Debug, Clone, Copy)]
pub struct WallClock {
    epoch: std::time::Instant,
}

impl WallClock {
    /// A wall clock whose epoch is now.
    pub fn new() -> Self {
        WallClock {
            epoch: std::time::Instant::now(),
        }
    }
    /// A wall clock with the given epoch (share one epoch between threads).
    pub fn with_epoch(epoch: std::time::Instant) -> Self {
        WallClock { epoch }
    }
    /// The epoch.
    pub fn epoch(&self) -> std::time::Instant {
        self.epoch
    }
}

impl Default for WallClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for WallClock {
    fn now(&self) -> Time {
        Time(self.epoch.elapsed())
    }
    fn sleep_until(&mut self, t: Time) {
        let now = self.now();
        if t > now {
            std::thread::sleep(t.saturating_since(now));
        }
    }
}

/// A simulated clock: `sleep_until` jumps forward, so tests run faster than real time.
#[derive(Debug, Clone, Copy, Default)]
pub struct SimClock {
    now: Time,
}

impl SimClock {
    /// A simulated clock at `t`.
    pub fn new(t: Time) -> Self {
        SimClock { now: t }
    }
    /// Move the clock forward by `d`.
    pub fn advance(&mut self, d: Duration) {
        self.now += d;
    }
    /// Set the clock (it never goes backwards).
    pub fn set(&mut self, t: Time) {
        if t > self.now {
            self.now = t;
        }
    }
}

impl Clock for SimClock {
    fn now(&self) -> Time {
        self.now
    }
    fn sleep_until(&mut self, t: Time) {
        self.set(t);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_clock_jumps_and_never_goes_back() {
        let mut c = SimClock::default();
        c.sleep(Duration::from_millis(40));
        assert_eq!(c.now(), Time::from_millis(40));
        c.sleep_until(Time::from_millis(10));
        assert_eq!(c.now(), Time::from_millis(40));
        assert_eq!(Time::from_millis(40).secs_since(Time::from_millis(50)), 0.0);
        assert!((Time::from_millis(1500).as_secs_f64() - 1.5).abs() < 1e-12);
    }

    #[test]
    fn wall_clock_advances() {
        let mut c = WallClock::new();
        let a = c.now();
        c.sleep(Duration::from_millis(2));
        assert!(c.now().saturating_since(a) >= Duration::from_millis(2));
    }
}
