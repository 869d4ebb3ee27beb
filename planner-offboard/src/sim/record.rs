//! MCAP.
use super::run::RunResult;
use super::scenario::Scene;
use rgf_controller::model::Model;
use std::path::Path;

/// Writes the run.
pub fn write(
    _path: &Path,
    _model: &Model<9>,
    _scene: &Scene,
    _run: &RunResult,
) -> Result<(), String> {
    Err("not yet".into())
}
