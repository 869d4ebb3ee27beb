//! Fuzz the planner.toml and scenario loaders on arbitrary text: never a panic, and a
//! scenario the loader accepts has no errors.
#![no_main]

use libfuzzer_sys::fuzz_target;
use rgf_planner::config::NodeConfig;
use rgf_planner::sim::Scenario;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(c) = toml::from_str::<NodeConfig>(text) {
        let _ = c.errors();
    }
    if let Ok(s) = Scenario::from_toml_str(text, "fuzz.toml") {
        assert!(s.errors().is_empty());
    }
});
