//! Fuzz the `rgf-grasp-problem/1` parser and the start-collision check on arbitrary JSON:
//! never a panic; every problem the parser accepts binds to the model or is refused with an
//! error (no panic in the start check either).
#![no_main]

use libfuzzer_sys::fuzz_target;
use rgf_planner::controller_kin::ControllerKin;
use rgf_planner::problem::parse_problems;
use rgf_planner::start_check::start_collision;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok((problems, _)) = parse_problems(text) {
        let mut kin = ControllerKin::dinova().expect("embedded model");
        for p in &problems {
            let _ = start_collision(p, &mut kin);
        }
    }
});
