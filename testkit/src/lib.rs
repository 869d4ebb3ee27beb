//! Tooling for RGF's tests and benchmarks; nothing here runs on the robot.
//!
//! The real-time library (`rgf-controller`) and the planner (`rgf-planner`) hold only what
//! their processes run; what only checks or measures them lives here:
//!
//! * [`golden`]: the check of our fabric against the reference package's golden files
//!   (`testdata/golden`);
//! * [`scenario`]: the seeded random scenes of the benchmarks and behaviour tests.
//!
//! Binaries: `rgf-bench` (golden check, fabric step timing, the safety benchmark) and
//! `rgf-loop-bench` (the RT loop's period error). `rgf-bench` is also built for the Orin
//! (`deploy/orin/build.sh`) to time the step there; it is a benchmark, not part of the
//! robot's control path. Benchmarks (`benches/`), the tuning example (`examples/tune.rs`)
//! and the integration tests that need this tooling (`tests/`) are in this crate too.

pub mod golden;
pub mod scenario;
