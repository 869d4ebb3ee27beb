//! Printing the binaries' results on stdout: a closed pipe (e.g. `| head -1`) ends the
//! process quietly with exit 0 instead of a panic. Shared by `rgf-planner` and rgf-testkit's
//! `rgf-planner-bench`.

use std::io::Write;
use std::process::ExitCode;

/// Prints one JSON line on stdout; `Some(exit code)` when stdout is gone (a closed pipe,
/// e.g. `| head -1`: exit 0 quietly) or failed.
pub fn print_line<T: serde::Serialize>(v: &T) -> Option<ExitCode> {
    print_text(&serde_json::to_string(v).expect("serializable"))
}

/// Prints `text` and a newline on stdout (see [`print_line`]).
pub fn print_text(text: &str) -> Option<ExitCode> {
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|()| out.flush()) {
        Ok(()) => None,
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Some(ExitCode::SUCCESS),
        Err(e) => {
            eprintln!("error: stdout: {e}");
            Some(ExitCode::FAILURE)
        }
    }
}
