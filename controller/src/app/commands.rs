//! The controller's other subcommands: `check-config` and `record-fault`.

use crate::app::Setup;
use crate::fault_marker::FaultMarker;
use std::process::ExitCode;

/// `rgf-controller check-config FILE`: every error of every file, or a summary.
pub fn check_config(file: &std::path::Path) -> ExitCode {
    match Setup::load(file) {
        Ok(s) => {
            println!("{}: valid", file.display());
            println!("{}", s.summary());
            ExitCode::SUCCESS
        }
        Err(errors) => {
            for e in &errors {
                eprintln!("error: {e}");
            }
            eprintln!(
                "{}: {} error(s); the controller will not start",
                file.display(),
                errors.len()
            );
            ExitCode::from(2)
        }
    }
}

/// `rgf-controller record-fault FILE`, for systemd's `ExecStopPost=`.
pub fn record_fault_after_exit(file: &std::path::Path) -> ExitCode {
    let loaded = match crate::rt::config::ControllerConfig::load(file) {
        Ok(l) => l,
        Err(errors) => {
            for e in &errors {
                eprintln!("error: {e}");
            }
            return ExitCode::from(2);
        }
    };
    let Some(marker) = loaded.fault_marker_path.map(FaultMarker::new) else {
        println!(
            "{}: no [supervision] fault_marker: nothing recorded",
            file.display()
        );
        return ExitCode::SUCCESS;
    };
    let Ok(result) = std::env::var("SERVICE_RESULT") else {
        eprintln!("error: $SERVICE_RESULT is not set (run this from systemd's ExecStopPost=)");
        return ExitCode::from(2);
    };
    let code = std::env::var("EXIT_CODE").unwrap_or_default();
    let status = std::env::var("EXIT_STATUS").unwrap_or_default();
    if result == "success" || (code == "exited" && status == "2") {
        return ExitCode::SUCCESS;
    }
    match marker.read() {
        Ok(Some(_)) => ExitCode::SUCCESS, // the process recorded the fault itself
        Ok(None) => match marker.record(&format!(
            "systemd: SERVICE_RESULT={result} EXIT_CODE={code} EXIT_STATUS={status}"
        )) {
            Ok(()) => {
                println!("fault recorded in {}", marker.path().display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
