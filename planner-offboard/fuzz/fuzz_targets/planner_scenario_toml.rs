//! Fuzz the planner.toml and scenario loaders on arbitrary text: the body is
//! `rgf_planner::fuzzing::planner_scenario_toml` (also run on stable in `cargo test`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| rgf_planner::fuzzing::planner_scenario_toml(data));
