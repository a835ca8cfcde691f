//! Fuzz target `ros_json`: see fuzz/entries.rs and fuzz/README.md.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| gaincert_fuzz::ros_json(data));
