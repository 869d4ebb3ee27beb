//! Pictures.
use super::run::RunResult;
use super::scenario::Scene;
use std::path::Path;

/// Draws the run.
pub fn draw(_path: &Path, _scene: &Scene, _run: &RunResult) -> Result<(), String> {
    Err("not yet".into())
}
