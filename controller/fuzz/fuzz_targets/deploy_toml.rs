//! Fuzz the deploy-config loaders (controller.toml, robot.toml, hal.toml) on arbitrary text.
//! Loading must never panic, and a config a loader accepts must have no range errors (the
//! one-error and every-error paths agree).
#![no_main]

use libfuzzer_sys::fuzz_target;
use rgf_controller::config::RobotConfig;
use rgf_controller::rt::config::ControllerConfig;
use rgf_hal::config::HalConfig;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(c) = ControllerConfig::parse(text, "fuzz.toml") {
        let all = c.errors();
        assert_eq!(
            ControllerConfig::from_toml_str(text, "fuzz.toml").is_ok(),
            all.is_empty()
        );
    }
    let _ = RobotConfig::from_toml_str(text, "fuzz.toml");
    if let Ok(h) = HalConfig::from_toml_str(text, [1.0; 6]) {
        assert!(h.errors().is_empty());
    }
});
