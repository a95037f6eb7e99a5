//! The telemetry link's frame decoder on arbitrary bytes: it must never
//! panic, and every message it accepts must survive a re-encode and decode
//! unchanged.
#![no_main]

use cb_onboard::link;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    for part in data.split(|&b| b == 0) {
        let mut frame = part.to_vec();
        if let Ok(msg) = link::decode(&mut frame) {
            let mut buf = vec![0u8; part.len() + 64];
            let enc = link::encode(&msg, &mut buf).expect("a decoded message re-encodes");
            let n = enc.len() - 1;
            let mut again = enc[..n].to_vec();
            assert_eq!(link::decode(&mut again), Ok(msg));
        }
    }
});
