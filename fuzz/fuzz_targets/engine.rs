//! `cargo fuzz run engine` (from `fuzz/`): random scenes through the engine; see harness.rs.

#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../harness.rs"]
mod harness;

fuzz_target!(|data: &[u8]| harness::run(data));
