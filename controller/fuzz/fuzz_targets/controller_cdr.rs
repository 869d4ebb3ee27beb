//! Fuzz the controller's input path: the CDR of every message it reads, through the
//! bridge's conversions into a live controller (`rgf_controller::fuzzing::ControllerInputs`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use rgf_controller::app::{arm_joint_names, Setup};
use rgf_controller::fuzzing::ControllerInputs;
use std::sync::Mutex;

static INPUTS: Mutex<Option<ControllerInputs>> = Mutex::new(None);

fuzz_target!(|data: &[u8]| {
    let mut g = INPUTS.lock().unwrap_or_else(|e| e.into_inner());
    let c = g.get_or_insert_with(|| {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../deploy/dinova/controller.toml");
        let s = Setup::load(std::path::Path::new(dir)).expect("deploy config");
        let mut q = [0.0; 9];
        q[3..].copy_from_slice(&s.hal.mock.arm.initial_positions);
        ControllerInputs::new(s.controller(), arm_joint_names(&s.model), s.input_limits(), q)
    });
    c.run(data);
});
