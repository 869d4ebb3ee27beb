//! Fuzz the `rgf-grasp-problem/1` parser and the start-collision check on arbitrary JSON:
//! the body is `rgf_planner::fuzzing::problem_json` (also run on stable in `cargo test`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use rgf_planner::controller_kin::ControllerKin;

fuzz_target!(|data: &[u8]| {
    let mut kin = ControllerKin::dinova().expect("embedded model");
    rgf_planner::fuzzing::problem_json(&mut kin, data);
});
