//! `cargo fuzz run bodies` (from `fuzz/`): the engine target's scenes with two elastic bodies.

#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../harness.rs"]
mod harness;

fuzz_target!(|data: &[u8]| harness::run_bodies(data));
