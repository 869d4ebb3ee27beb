//! Tooling for RGF's tests and benchmarks; nothing here runs on the robot.
//!
//! The real-time library (`rgf-controller`) and the planner (`rgf-planner`) hold only what
//! their processes run; what only checks or measures them lives here:
//!
//! * [`golden`]: the check of our fabric against the reference package's golden files
//!   (`testdata/golden`);
//! * [`scenario`]: the seeded random scenes of the benchmarks and behaviour tests;
//! * `chain` (feature `planner`): `ChainModel`, an independent URDF-chain implementation of
//!   the planner's `Kinematics`, the oracle the planner's answers are checked with;
//! * `planner_bench` (feature `planner`): the planner benchmark over a problem folder.
//!
//! Binaries: `rgf-bench` (golden check, fabric step timing, the safety benchmark),
//! `rgf-loop-bench` (the RT loop's period error) and `rgf-planner-bench` (feature `planner`;
//! until this crate `rgf-planner bench`). `rgf-bench` is also built for the Orin
//! (`deploy/orin/build.sh`, without the feature `planner`) to time the step there; it is a
//! benchmark, not part of the robot's control path. Benchmarks (`benches/`), the tuning
//! example (`examples/tune.rs`) and the integration tests that need this tooling (`tests/`)
//! are in this crate too.
//!
//! The feature `planner` (default) adds `rgf-planner` and what needs it.

#[cfg(feature = "planner")]
pub mod chain;
pub mod golden;
#[cfg(feature = "planner")]
pub mod planner_bench;
pub mod scenario;
