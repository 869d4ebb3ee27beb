//! Fuzz the deploy-config loaders (controller.toml, robot.toml, hal.toml) on arbitrary text:
//! the body is `rgf_controller::fuzzing::deploy_toml` (also run on stable in `cargo test`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| rgf_controller::fuzzing::deploy_toml(data));
