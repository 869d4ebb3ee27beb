//! Fuzz the robot model builder on arbitrary URDF text with the deployed robot.toml: it
//! must never panic (errors name the file and field).
#![no_main]

use libfuzzer_sys::fuzz_target;
use rgf_controller::config::RobotConfig;
use rgf_controller::model::Model;

const ROBOT: &str = include_str!("../../../deploy/dinova/robot.toml");

fuzz_target!(|data: &[u8]| {
    let Ok(urdf) = std::str::from_utf8(data) else {
        return;
    };
    let cfg = RobotConfig::from_toml_str(ROBOT, "robot.toml").expect("deployed robot.toml");
    let _ = Model::<9>::from_urdf_str(urdf, "fuzz.urdf", &cfg, "robot.toml");
});
