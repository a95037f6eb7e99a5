//! Scalar transcendental functions of the bonus: `libm` by default; with the
//! `micromath` feature, `micromath`'s faster approximate `exp`. Everything else
//! in the crate calls these, so the switch is in one place.
//!
//! Only `exp` is switched. Measured here over their working ranges, micromath's
//! `exp` has a relative error of at most 2.4e-3, but its `ln` an absolute error
//! of up to 0.118 (at 0.375), which would move the `-ln sigma^2` term of the KL
//! by up to 0.24 nats per latent dimension; `ln` and `ln_1p` therefore stay on
//! `libm` in both builds.

/// `e^x`.
#[inline]
pub fn exp(x: f32) -> f32 {
    #[cfg(feature = "micromath")]
    {
        micromath::F32Ext::exp(x)
    }
    #[cfg(not(feature = "micromath"))]
    {
        libm::expf(x)
    }
}

/// Natural logarithm.
#[inline]
pub fn ln(x: f32) -> f32 {
    libm::logf(x)
}

/// `ln(1 + x)`, accurate for small `x`.
#[inline]
pub fn ln_1p(x: f32) -> f32 {
    libm::log1pf(x)
}

/// `round(v).clamp(-128.0, 127.0) as i8` (`round` half away from zero, as
/// `roundf`; `f32::round` needs std), bit for bit, from one truncating
/// conversion of `2 v` and integer steps (the clamp is one `SSAT`), which
/// the Cortex-M4 runs in fewer instructions than `roundf`'s bit
/// manipulation or a test of the remainder `v - trunc(v)`.
///
/// `2 v` is exact (a power-of-two scale) unless it overflows, and `q =
/// trunc(2 v)` gives `floor(|v| + 1/2) = (|q| + 1) / 2` (integer division):
/// `floor((x + 1) / 2) = floor((floor(x) + 1) / 2)` for `x = 2 |v| >= 0`.
/// The sign is put back and the result clamped to int8. Beyond `|2 v| >=
/// 2^31` the conversion saturates, which the clamp maps to the int8 end,
/// as `roundf` then the clamp does; NaN converts to 0, as `NaN as i8` is 0.
#[inline(always)]
pub fn round_to_i8(v: f32) -> i8 {
    let q = (v * 2.0) as i32;
    let a = q.unsigned_abs();
    // At most 2^30: fits an i32 with either sign.
    let r = ((a >> 1) + (a & 1)) as i32;
    (if q < 0 { -r } else { r }).clamp(-128, 127) as i8
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;

    #[test]
    fn round_to_i8_is_round_then_clamp() {
        let reference = |v: f32| libm::roundf(v).clamp(-128.0, 127.0) as i8;
        let mut cases = std::vec![
            0.0f32,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.499_999_97,
            -0.499_999_97,
            126.5,
            127.49,
            127.5,
            -127.5,
            -128.5,
            -128.49,
            511.9,
            512.0,
            -512.5,
            1e9,
            -1e9,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            f32::MIN_POSITIVE,
            8_388_607.5,
            16_777_216.0,
        ];
        // Every float in [-200, 200] on a fine grid, and the neighbours of
        // every half-integer there.
        for i in -400_000..=400_000 {
            cases.push(i as f32 * 5e-4);
        }
        for h in -401..=401 {
            let v = h as f32 * 0.5;
            cases.extend([
                v,
                f32::from_bits(v.to_bits() + 1),
                f32::from_bits(v.to_bits().wrapping_sub(1)),
            ]);
        }
        for v in cases {
            assert_eq!(round_to_i8(v), reference(v), "{v:e}");
        }
    }
}
