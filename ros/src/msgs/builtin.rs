//! `builtin_interfaces/Time` and `Duration`.

use super::*;

/// `builtin_interfaces/Time`: seconds and nanoseconds since the Unix epoch (ROS time).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, < 1e9.
    pub nanosec: u32,
}

impl Time {
    /// From nanoseconds since the epoch (saturating at the i32 second range).
    pub fn from_nanos(ns: i64) -> Self {
        let sec = ns.div_euclid(1_000_000_000);
        let nanosec = ns.rem_euclid(1_000_000_000) as u32;
        Self {
            sec: sec.clamp(i32::MIN as i64, i32::MAX as i64) as i32,
            nanosec,
        }
    }
    /// Nanoseconds since the epoch.
    pub fn to_nanos(self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }
    /// Whether `nanosec` is in range.
    pub fn is_valid(self) -> bool {
        self.nanosec < 1_000_000_000
    }
    /// The system clock now (ROS time without simulation).
    pub fn now() -> Self {
        Self::from_nanos(system_now_ns())
    }
}

/// `builtin_interfaces/Duration`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, < 1e9.
    pub nanosec: u32,
}

impl Duration {
    /// From seconds.
    pub fn from_secs_f64(s: f64) -> Self {
        let t = Time::from_nanos((s * 1e9) as i64);
        Self {
            sec: t.sec,
            nanosec: t.nanosec,
        }
    }
}

/// The system clock (CLOCK_REALTIME) in nanoseconds since the epoch.
pub fn system_now_ns() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}
