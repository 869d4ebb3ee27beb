//! Fuzz the robot model builder on arbitrary URDF text with the deployed robot.toml: the
//! body is `rgf_controller::fuzzing::urdf_model` (also run on stable in `cargo test`).
#![no_main]

use libfuzzer_sys::fuzz_target;
use rgf_controller::config::RobotConfig;

const ROBOT: &str = include_str!("../../../deploy/dinova/robot.toml");

fuzz_target!(|data: &[u8]| {
    let cfg = RobotConfig::from_toml_str(ROBOT, "robot.toml").expect("deployed robot.toml");
    rgf_controller::fuzzing::urdf_model(&cfg, data);
});
