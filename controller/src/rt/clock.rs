//! The real-time clock and thread setup: absolute-deadline sleeps on CLOCK_MONOTONIC
//! (`clock_nanosleep` with TIMER_ABSTIME, so periods do not drift), SCHED_FIFO and
//! `mlockall` when the process is permitted.

use rgf_hal::{Clock, Time};

/// CLOCK_MONOTONIC with absolute-deadline sleeps; `now()` is the time since construction.
#[derive(Debug, Clone, Copy)]
pub struct MonotonicClock {
    epoch_ns: u64,
}

fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

impl MonotonicClock {
    /// A clock whose epoch is now.
    pub fn new() -> Self {
        Self {
            epoch_ns: monotonic_ns(),
        }
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for MonotonicClock {
    fn now(&self) -> Time {
        Time::from_nanos(monotonic_ns().saturating_sub(self.epoch_ns))
    }

    fn sleep_until(&mut self, t: Time) {
        let abs = self.epoch_ns + t.as_duration().as_nanos() as u64;
        let ts = libc::timespec {
            tv_sec: (abs / 1_000_000_000) as libc::time_t,
            tv_nsec: (abs % 1_000_000_000) as libc::c_long,
        };
        loop {
            // SAFETY: `ts` is a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
            let r = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    std::ptr::null_mut(),
                )
            };
            if r != libc::EINTR {
                break;
            }
        }
    }
}

/// What real-time setup succeeded.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RealtimeSetup {
    /// SCHED_FIFO at the requested priority.
    pub fifo: bool,
    /// All current and future pages locked.
    pub locked: bool,
    /// Warnings for what was not permitted.
    pub warnings: Vec<String>,
}

/// Puts the calling thread on SCHED_FIFO at `priority` and locks memory, as far as
/// permitted (CAP_SYS_NICE / CAP_IPC_LOCK or rlimits). Call before entering the loop.
pub fn setup_realtime(priority: i32, lock_memory: bool) -> RealtimeSetup {
    let mut out = RealtimeSetup::default();
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: plain syscalls on the calling thread with a valid parameter struct.
    let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if r == 0 {
        out.fifo = true;
    } else {
        out.warnings.push(format!(
            "SCHED_FIFO priority {priority} not permitted ({}); running with normal scheduling (grant CAP_SYS_NICE, see deploy/orin)",
            std::io::Error::last_os_error()
        ));
    }
    if lock_memory {
        // SAFETY: mlockall takes flags only.
        let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if r == 0 {
            out.locked = true;
        } else {
            out.warnings.push(format!(
                "mlockall not permitted ({}); page faults may delay ticks (grant CAP_IPC_LOCK)",
                std::io::Error::last_os_error()
            ));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sleeps_until_an_absolute_deadline() {
        let mut c = MonotonicClock::new();
        let t = c.now() + std::time::Duration::from_millis(5);
        c.sleep_until(t);
        assert!(c.now() >= t);
        // A deadline in the past returns at once.
        let before = c.now();
        c.sleep_until(Time::from_nanos(0));
        assert!(c.now().secs_since(before) < 0.05);
    }
}
