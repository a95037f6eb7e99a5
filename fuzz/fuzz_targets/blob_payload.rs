//! The input is a blob payload; the target appends its correct CRC-32 so every
//! mutation reaches the postcard decoder and the validator.
#![no_main]

mod common;

fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 { 0xEDB8_8320 ^ (crc >> 1) } else { crc >> 1 };
        }
    }
    !crc
}

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let mut blob = data.to_vec();
    blob.extend_from_slice(&crc32(data).to_le_bytes());
    common::exercise(&blob);
});
