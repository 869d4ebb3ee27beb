//! systemd's readiness and watchdog protocol (`sd_notify(3)`), written out: one datagram
//! such as `READY=1` or `WATCHDOG=1` to the unix socket named by `$NOTIFY_SOCKET` (a path,
//! or `@name` for the abstract namespace). Without `$NOTIFY_SOCKET` (not started by a
//! `Type=notify` unit) every call is a no-op. `$WATCHDOG_USEC` (set by systemd when the unit
//! has `WatchdogSec=`) is the watchdog period; `$WATCHDOG_PID`, when set, must be ours.
//!
//! Written here rather than taken from a crate: the protocol is one `sendto` of a short text
//! and the crates that wrap it (`sd-notify`, `libsystemd`) add nothing we need.

use std::os::unix::net::{SocketAddr, UnixDatagram};
use std::time::Duration;

/// A connection to systemd's notification socket.
#[derive(Debug)]
pub struct Notifier {
    socket: UnixDatagram,
    addr: SocketAddr,
    watchdog: Option<Duration>,
}

/// Why the notification socket could not be used.
#[derive(Debug, thiserror::Error)]
pub enum NotifyError {
    /// `$NOTIFY_SOCKET` is not a usable address.
    #[error("NOTIFY_SOCKET={0:?} is not a unix socket path or @abstract name")]
    Address(String),
    /// Creating the socket or sending failed.
    #[error("sd_notify: {0}")]
    Io(#[from] std::io::Error),
}

impl Notifier {
    /// From the environment systemd gives a `Type=notify` service; `Ok(None)` when not
    /// started by such a unit.
    pub fn from_env() -> Result<Option<Self>, NotifyError> {
        let Some(name) = std::env::var_os("NOTIFY_SOCKET") else {
            return Ok(None);
        };
        let name = name.to_string_lossy().into_owned();
        let addr = address(&name)?;
        let ours = std::env::var("WATCHDOG_PID")
            .ok()
            .and_then(|p| p.parse::<u32>().ok())
            .is_none_or(|p| p == std::process::id());
        let watchdog = std::env::var("WATCHDOG_USEC")
            .ok()
            .and_then(|u| u.parse::<u64>().ok())
            .filter(|&u| u > 0 && ours)
            .map(Duration::from_micros);
        Ok(Some(Self {
            socket: UnixDatagram::unbound()?,
            addr,
            watchdog,
        }))
    }

    /// The watchdog period systemd expects pings within, if it watches us.
    pub fn watchdog(&self) -> Option<Duration> {
        self.watchdog
    }

    /// Sends one notification, e.g. `"READY=1"`, `"WATCHDOG=1"`, `"STOPPING=1"`,
    /// `"STATUS=..."`.
    pub fn notify(&self, state: &str) -> Result<(), NotifyError> {
        self.socket.send_to_addr(state.as_bytes(), &self.addr)?;
        Ok(())
    }
}

fn address(name: &str) -> Result<SocketAddr, NotifyError> {
    let bad = || NotifyError::Address(name.to_owned());
    if let Some(abs) = name.strip_prefix('@') {
        use std::os::linux::net::SocketAddrExt;
        SocketAddr::from_abstract_name(abs.as_bytes()).map_err(|_| bad())
    } else if name.starts_with('/') {
        SocketAddr::from_pathname(name).map_err(|_| bad())
    } else {
        Err(bad())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sends_datagrams_to_a_path_socket() {
        let dir = std::env::temp_dir().join(format!("rgf-sdnotify-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("notify");
        let rx = UnixDatagram::bind(&path).unwrap();
        let n = Notifier {
            socket: UnixDatagram::unbound().unwrap(),
            addr: address(path.to_str().unwrap()).unwrap(),
            watchdog: None,
        };
        n.notify("READY=1").unwrap();
        n.notify("WATCHDOG=1").unwrap();
        let mut buf = [0u8; 64];
        let k = rx.recv(&mut buf).unwrap();
        assert_eq!(&buf[..k], b"READY=1");
        let k = rx.recv(&mut buf).unwrap();
        assert_eq!(&buf[..k], b"WATCHDOG=1");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn refuses_relative_addresses() {
        assert!(matches!(address("notify"), Err(NotifyError::Address(_))));
        assert!(address("@rgf-test").is_ok());
    }
}
