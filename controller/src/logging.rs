//! The processes' logs (`rgf-controller`, `rgf-planner node`, the tools): `tracing` events
//! printed on stderr, one line each, `LEVEL target: message`.
//!
//! - Levels from `RUST_LOG` (`error`, `warn`, `info`, `debug`, `trace`, or per target, e.g.
//!   `RUST_LOG=rgf_controller=debug`); default `info`.
//! - Under systemd (`JOURNAL_STREAM` set: stderr goes to the journal) the lines carry no
//!   timestamp and no colour, journald stamps them itself; on a terminal they are coloured.
//!
//! Nothing on the real-time thread logs: the loop counts, the report prints after it.
//! A program's *output* (a report, `check-config`'s verdict and the list of errors it
//! found) is not a log and is printed as it is.

use std::io::IsTerminal;
use tracing_subscriber::EnvFilter;

/// Installs the stderr subscriber once (later calls, e.g. from tests, do nothing).
pub fn init() {
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let journald = std::env::var_os("JOURNAL_STREAM").is_some();
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(!journald && std::io::stderr().is_terminal());
    // try_init: an already installed subscriber (a second init) is not an error worth
    // stopping for; the first one keeps logging.
    let installed = if journald {
        builder.without_time().try_init()
    } else {
        builder.try_init()
    };
    if installed.is_err() {
        tracing::debug!("a log subscriber was already installed");
    }
}
