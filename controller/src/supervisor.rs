//! Process supervision of `rgf-controller`: never a zombie.
//!
//! - **Panic, anywhere** (RT thread, ROS 2 bridge, main): the hook records the fault in the
//!   [`FaultMarker`], asks the loop for its controlled stop (the same flag SIGTERM sets) and
//!   arms a deadline: if the process has not ended `panic_exit_s` after the panic, the
//!   supervisor thread ends it with exit status 101. The binary catches a panic of the loop
//!   itself and drives the HAL's stop path (`deactivate`: ramp to zero within the
//!   acceleration limits, then disable) before it exits.
//! - **SIGTERM / SIGINT**: a controlled stop; if the loop does not end within `stop_grace_s`
//!   (a wedged driver call), the supervisor thread records the fault and exits with 1.
//! - **SIGUSR1**: resume a controller that started paused after a fault (the marker is
//!   removed by the supervisor thread, off the RT thread).
//! - **systemd watchdog**: `READY=1` once the loop's tick counter first advances, then
//!   `WATCHDOG=1` only while it keeps advancing; a wedged loop stops the pings and systemd
//!   (`WatchdogSec=`) kills and restarts the unit.
//!
//! The RT side only touches atomics ([`tick`], [`take_resume`], [`stop_flag`]).

use crate::fault_marker::FaultMarker;
use crate::sd_notify::Notifier;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::OnceLock;
use std::time::Duration;

static STOP: AtomicBool = AtomicBool::new(false);
static RESUME_REQUEST: AtomicBool = AtomicBool::new(false);
static RESUMED: AtomicBool = AtomicBool::new(false);
static TICKS: AtomicU64 = AtomicU64::new(0);
static PANIC_AT_NS: AtomicU64 = AtomicU64::new(0);
static STOP_AT_NS: AtomicU64 = AtomicU64::new(0);
static SETTINGS: OnceLock<Settings> = OnceLock::new();

/// Exit status after a panic (Rust's own).
pub const PANIC_EXIT: i32 = 101;
/// Exit status after a fault (and a stop that did not finish in time).
pub const FAULT_EXIT: i32 = 1;

/// What the supervisor needs from `controller.toml`'s `[supervision]`.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Where faults are recorded (none: not recorded).
    pub fault_marker: Option<FaultMarker>,
    /// Panic → the process ends at the latest after this.
    pub panic_exit: Duration,
    /// SIGTERM → the process ends at the latest after this.
    pub stop_grace: Duration,
}

/// CLOCK_MONOTONIC in ns (async-signal-safe); never 0.
fn mono_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec we own; it is async-signal-safe.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    (ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64).max(1)
}

extern "C" fn on_stop_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
    let _ = STOP_AT_NS.compare_exchange(0, mono_ns(), Ordering::SeqCst, Ordering::SeqCst);
}

extern "C" fn on_resume_signal(_: libc::c_int) {
    RESUME_REQUEST.store(true, Ordering::SeqCst);
}

/// Installs the panic hook and the signal handlers. Call once, first thing in `main`.
pub fn install(settings: Settings) -> Result<(), String> {
    SETTINGS
        .set(settings)
        .map_err(|_| "supervisor installed twice".to_string())?;
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let first = PANIC_AT_NS
            .compare_exchange(0, mono_ns(), Ordering::SeqCst, Ordering::SeqCst)
            .is_ok();
        STOP.store(true, Ordering::SeqCst);
        default(info);
        if first {
            let s = SETTINGS.get();
            tracing::error!(
                "fault: panic; stopping the drivers, the process ends within {:.1} s",
                s.map_or(0.0, |s| s.panic_exit.as_secs_f64())
            );
            record_fault(&format!("panic: {info}"));
        }
    }));
    for (sig, handler) in [
        (libc::SIGINT, on_stop_signal as extern "C" fn(libc::c_int)),
        (libc::SIGTERM, on_stop_signal),
        (libc::SIGUSR1, on_resume_signal),
    ] {
        // SAFETY: the handlers only perform atomic stores and clock_gettime
        // (async-signal-safe).
        let r = unsafe { libc::signal(sig, handler as *const () as libc::sighandler_t) };
        if r == libc::SIG_ERR {
            return Err(format!(
                "cannot install the handler of signal {sig}: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    Ok(())
}

/// Writes the fault marker (if configured); a failure is printed, never dropped silently.
pub fn record_fault(reason: &str) {
    if let Some(m) = SETTINGS.get().and_then(|s| s.fault_marker.as_ref()) {
        match m.record(reason) {
            Ok(()) => tracing::info!("fault recorded in {}", m.path().display()),
            Err(e) => tracing::error!("{e}"),
        }
    }
}

/// The flag a signal or a panic sets to request the loop's controlled stop.
pub fn stop_flag() -> &'static AtomicBool {
    &STOP
}

/// Whether a panic happened anywhere in the process.
pub fn panicked() -> bool {
    PANIC_AT_NS.load(Ordering::SeqCst) != 0
}

/// One loop tick happened (RT-safe: one atomic add).
pub fn tick() {
    TICKS.fetch_add(1, Ordering::Relaxed);
}

/// An operator resumed by other means than SIGUSR1 (the ROS 2 resume service): the same
/// path, the fault marker is removed and [`take_resume`] reports it.
pub fn request_resume() {
    RESUME_REQUEST.store(true, Ordering::SeqCst);
}

/// Whether an operator resumed since the last call (RT-safe).
pub fn take_resume() -> bool {
    RESUMED.swap(false, Ordering::AcqRel)
}

/// Starts the supervisor thread (not real-time: start it before the RT setup). It ends
/// with the process.
pub fn spawn(notifier: Option<Notifier>) -> Result<(), String> {
    std::thread::Builder::new()
        .name("supervisor".into())
        .spawn(move || watch(notifier))
        .map(|_| ())
        .map_err(|e| format!("supervisor thread: {e}"))
}

fn notify(n: Option<&Notifier>, msg: &str, failed: &mut bool) {
    if let Some(n) = n {
        if let Err(e) = n.notify(msg) {
            if !*failed {
                tracing::warn!("{e} (systemd will not see {msg})");
            }
            *failed = true;
        }
    }
}

fn watch(notifier: Option<Notifier>) {
    const POLL: Duration = Duration::from_millis(10);
    let s = SETTINGS.get().cloned().unwrap_or(Settings {
        fault_marker: None,
        panic_exit: Duration::from_millis(900),
        stop_grace: Duration::from_secs(3),
    });
    let n = notifier.as_ref();
    let ping_every = n.and_then(|n| n.watchdog()).map(|w| w / 4);
    let (mut ready, mut stopping, mut failed) = (false, false, false);
    let mut pinged_ticks = 0u64;
    let mut last_ping = std::time::Instant::now();
    loop {
        std::thread::sleep(POLL);
        let now = mono_ns();
        let ticks = TICKS.load(Ordering::Relaxed);
        if ticks > 0 && !ready {
            notify(n, "READY=1", &mut failed);
            ready = true;
        }
        if let Some(every) = ping_every {
            if ticks > pinged_ticks && last_ping.elapsed() >= every {
                notify(n, "WATCHDOG=1", &mut failed);
                pinged_ticks = ticks;
                last_ping = std::time::Instant::now();
            }
        }
        if STOP.load(Ordering::SeqCst) && !stopping {
            notify(n, "STOPPING=1", &mut failed);
            stopping = true;
        }
        if RESUME_REQUEST.swap(false, Ordering::SeqCst) {
            if let Some(m) = &s.fault_marker {
                match m.clear() {
                    Ok(true) => {
                        tracing::info!("resumed by the operator; {} removed", m.path().display())
                    }
                    Ok(false) => tracing::info!("resumed by the operator"),
                    Err(e) => tracing::error!("{e}"),
                }
            }
            RESUMED.store(true, Ordering::Release);
            notify(n, "STATUS=resumed by the operator", &mut failed);
        }
        let p = PANIC_AT_NS.load(Ordering::SeqCst);
        if p != 0 && now.saturating_sub(p) >= s.panic_exit.as_nanos() as u64 {
            tracing::error!(
                "fatal: the process did not end within {:.1} s of a panic; exiting",
                s.panic_exit.as_secs_f64()
            );
            // SAFETY: _exit ends the process at once (no unwinding, no atexit handlers).
            unsafe { libc::_exit(PANIC_EXIT) };
        }
        let t = STOP_AT_NS.load(Ordering::SeqCst);
        if t != 0 && now.saturating_sub(t) >= s.stop_grace.as_nanos() as u64 {
            tracing::error!(
                "fatal: the controlled stop did not end within {:.1} s of the stop signal \
                 (wedged loop); exiting",
                s.stop_grace.as_secs_f64()
            );
            record_fault("the controlled stop did not end in time (wedged loop)");
            // SAFETY: as above.
            unsafe { libc::_exit(FAULT_EXIT) };
        }
    }
}
