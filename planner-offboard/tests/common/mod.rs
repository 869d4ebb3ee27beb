//! The planner set's dev problems for the tests that solve them (this crate's
//! `dev_problems.rs` and rgf-testkit's `planner_oracle.rs`, which includes this file).

use rgf_planner::controller_kin::ControllerKin;
use rgf_planner::problem::parse_problems;
use rgf_planner::{Problem, Solver, SqpSettings};

/// The planner set's dev problems (a copy in the repository: `testdata/PROVENANCE.md`).
pub const DATA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../testdata/planner-set/dev");

/// The problems of one file of the set.
pub fn load(name: &str) -> Vec<Problem> {
    parse_problems(&std::fs::read_to_string(format!("{DATA}/{name}")).unwrap())
        .unwrap()
        .0
}

/// Generous budget: CI machines are shared, and these tests check answers, not speed.
pub fn solver() -> Solver<ControllerKin> {
    let settings = SqpSettings {
        time_budget: std::time::Duration::from_secs(2),
        ..SqpSettings::default()
    };
    Solver::new(ControllerKin::dinova().unwrap(), settings)
}
