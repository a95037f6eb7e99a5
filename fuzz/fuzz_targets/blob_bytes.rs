//! Raw bytes straight into the loader: exercises the length, magic, version and
//! checksum checks (most mutations stop at the CRC).
#![no_main]

mod common;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    common::exercise(data);
});
