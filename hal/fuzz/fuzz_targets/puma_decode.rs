//! Fuzz the Puma frame decoder: the body is `rgf_hal::fuzzing::puma_decode` (also run on
//! stable in `cargo test`).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| rgf_hal::fuzzing::puma_decode(data));
