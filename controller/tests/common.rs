//! Helpers shared by the controller's integration tests (and rgf-testkit's, which include
//! this file with `#[path]`: its paths are relative to either crate's folder, both one level
//! below the repository root).
#![allow(dead_code)]

use rgf_controller::model::Model;
use std::path::PathBuf;

/// Path of a file under the repository root.
pub fn repo(path: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(path)
}

/// Path of a file under the repository's `testdata/` (copies of reference data; see
/// `testdata/PROVENANCE.md`).
pub fn testdata(path: &str) -> PathBuf {
    repo("testdata").join(path)
}

/// The deployed Dingo + Gen3 Lite model.
pub fn dinova() -> Model<9> {
    Model::load(&repo("deploy/dinova/robot.toml")).expect("deploy model loads")
}
