//! CRC-32 (IEEE 802.3 / ISO-HDLC, the zlib and PNG checksum), table driven.
//!
//! Written out here because cb-core's dependencies are limited to `libm`,
//! `micromath`, `heapless`, `serde` and `postcard`; postcard's CRC flavour needs the
//! `crc` crate as a direct dependency to construct its digest. The blob layout is
//! byte-for-byte what `postcard::to_slice_crc32` with `crc::CRC_32_ISO_HDLC` writes
//! (payload, then the CRC as 4 little-endian bytes); a test in `cb-blob` checks that
//! both agree.

const POLY: u32 = 0xEDB8_8320;

const TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut n = 0;
    while n < 256 {
        let mut c = n as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 { POLY ^ (c >> 1) } else { c >> 1 };
            k += 1;
        }
        table[n] = c;
        n += 1;
    }
    table
};

/// CRC-32 of `bytes` (initial value and final XOR `0xFFFF_FFFF`, reflected).
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xFFFF_FFFFu32;
    for &b in bytes {
        let idx = ((crc ^ u32::from(b)) & 0xFF) as u8;
        crc = TABLE[usize::from(idx)] ^ (crc >> 8);
    }
    crc ^ 0xFFFF_FFFF
}

#[cfg(test)]
mod tests {
    use super::crc32;

    #[test]
    fn check_value_of_the_standard_test_string() {
        // The catalogue "check" value of CRC-32/ISO-HDLC.
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn empty_input_is_zero() {
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn single_bit_flip_changes_the_checksum() {
        let a = *b"curiosity bottleneck";
        for byte in 0..a.len() {
            for bit in 0..8 {
                let mut b = a;
                b[byte] ^= 1 << bit;
                assert_ne!(crc32(&a), crc32(&b));
            }
        }
    }
}
