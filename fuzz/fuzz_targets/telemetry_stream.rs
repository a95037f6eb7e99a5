//! The telemetry link's frame decoder on arbitrary bytes: it must never
//! panic, and every message it accepts must re-encode to bytes that decode
//! and re-encode to the same bytes (compared as bytes: a NaN is not equal to
//! itself).
#![no_main]

use cb_onboard::link;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    for part in data.split(|&b| b == 0) {
        let mut frame = part.to_vec();
        if let Ok(msg) = link::decode(&mut frame) {
            let mut buf = vec![0u8; part.len() + 64];
            let first = link::encode(&msg, &mut buf)
                .expect("a decoded message re-encodes")
                .to_vec();
            let mut again = first[..first.len() - 1].to_vec();
            let msg2 = link::decode(&mut again).expect("a re-encoded message decodes");
            let mut buf2 = vec![0u8; first.len() + 64];
            let second = link::encode(&msg2, &mut buf2).expect("and re-encodes");
            assert_eq!(&first[..], &second[..]);
        }
    }
});
