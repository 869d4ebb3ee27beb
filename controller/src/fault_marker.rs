//! The fault marker: a small file `rgf-controller` writes when it ends on a fault (a panic,
//! a HAL fault, a stop that did not finish) and removes when an operator resumes. With
//! `[supervision] start_paused_after_fault = true` a controller that finds the marker at
//! start begins *paused*: it holds (damps to rest, keeps avoiding obstacles) and ignores
//! subgoals until resumed (`--resume`, or SIGUSR1 to the running process). Under systemd,
//! which restarts the unit on failure, a fault therefore never silently resumes motion.

use std::path::{Path, PathBuf};

/// The marker file (`[supervision] fault_marker`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FaultMarker {
    path: PathBuf,
}

impl FaultMarker {
    /// A marker at `path`.
    pub fn new(path: PathBuf) -> Self {
        Self { path }
    }

    /// The marker's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Records a fault: the file holds the reason and the wall-clock time (s since 1970).
    pub fn record(&self, reason: &str) -> Result<(), String> {
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        std::fs::write(
            &self.path,
            format!("unix_time = {t}\nreason = {reason:?}\n"),
        )
        .map_err(|e| {
            format!(
                "cannot write the fault marker {} ([supervision] fault_marker): {e}",
                self.path.display()
            )
        })
    }

    /// The recorded fault's text, if the marker exists.
    pub fn read(&self) -> Result<Option<String>, String> {
        match std::fs::read_to_string(&self.path) {
            Ok(s) => Ok(Some(s)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(format!(
                "cannot read the fault marker {} ([supervision] fault_marker): {e}",
                self.path.display()
            )),
        }
    }

    /// Removes the marker (an operator resumed); `Ok(false)` when there was none.
    pub fn clear(&self) -> Result<bool, String> {
        match std::fs::remove_file(&self.path) {
            Ok(()) => Ok(true),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
            Err(e) => Err(format!(
                "cannot remove the fault marker {} ([supervision] fault_marker): {e}",
                self.path.display()
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn record_read_clear() {
        let p = std::env::temp_dir().join(format!("rgf-marker-{}", std::process::id()));
        let m = FaultMarker::new(p.clone());
        let _ = std::fs::remove_file(&p);
        assert_eq!(m.read().unwrap(), None);
        m.record("hal: timeout").unwrap();
        assert!(m.read().unwrap().unwrap().contains("hal: timeout"));
        assert!(m.clear().unwrap());
        assert!(!m.clear().unwrap());
        let bad = FaultMarker::new(PathBuf::from("/nonexistent-dir/x/marker"));
        let e = bad.record("x").unwrap_err();
        assert!(
            e.contains("/nonexistent-dir/x/marker") && e.contains("fault_marker"),
            "{e}"
        );
    }
}
