//! TensorFlow Lite Micro's fixed-point requantisation, bit for bit (gemmlowp's
//! `SaturatingRoundingDoublingHighMul` and `RoundingDivideByPOT`, TFLM's
//! `MultiplyByQuantizedMultiplier` with double rounding), and the conversion
//! of a real multiplier to that form.

use crate::blob::Requant;

/// `a * b / 2^31` rounded to nearest as gemmlowp rounds it (a nudge of
/// +-2^30 then truncation: positive ties go up, negative ties towards zero),
/// saturating the one case that overflows (`a == b == i32::MIN`).
pub fn saturating_rounding_doubling_high_mul(a: i32, b: i32) -> i32 {
    if a == i32::MIN && b == i32::MIN {
        return i32::MAX;
    }
    let ab = i64::from(a) * i64::from(b);
    let nudge: i64 = if ab >= 0 { 1 << 30 } else { 1 - (1 << 30) };
    // |ab + nudge| / 2^31 < 2^31 here, so the cast is exact; `/` truncates
    // towards zero as C++ does.
    ((ab + nudge) / (1i64 << 31)) as i32
}

/// `x / 2^exponent` rounded to nearest, ties away from zero; `exponent` in
/// `0..=31` (larger values are clamped to 31).
pub fn rounding_divide_by_pot(x: i32, exponent: i32) -> i32 {
    let e = exponent.clamp(0, 31) as u32;
    let mask: i32 = ((1i64 << e) - 1) as i32;
    let remainder = x & mask;
    let threshold = (mask >> 1) + i32::from(x < 0);
    (x >> e) + i32::from(remainder > threshold)
}

/// `x * multiplier * 2^(shift - 31)`, rounded as TFLM rounds it.
pub fn multiply_by_quantized_multiplier(x: i32, r: Requant) -> i32 {
    multiply_by_quantized_multiplier_inlined(x, r)
}

/// [`multiply_by_quantized_multiplier`] itself (its one definition), always
/// inlined: the AVX2 int8 kernels requantise with it inside their output
/// loops. Everything else calls the function above, whose code this leaves
/// as it was.
#[inline(always)]
pub(crate) fn multiply_by_quantized_multiplier_inlined(x: i32, r: Requant) -> i32 {
    let left = r.shift.max(0);
    let right = (-r.shift).max(0);
    let shifted = if left >= 31 {
        if x == 0 {
            0
        } else if x > 0 {
            i32::MAX
        } else {
            i32::MIN
        }
    } else {
        // TFLM shifts in 32 bits and wraps on overflow; saturating is the
        // defined behaviour Rust offers and equals it wherever TFLM's is not
        // undefined.
        x.saturating_mul(1 << left)
    };
    rounding_divide_by_pot(
        saturating_rounding_doubling_high_mul(shifted, r.multiplier),
        right,
    )
}

/// The [`Requant`] form of a real multiplier `m >= 0` (TFLM's
/// `QuantizeMultiplier`): `m = q * 2^e` with `q` in `[0.5, 1)`, multiplier =
/// `round(q * 2^31)` (halved, with `e + 1`, if it rounds up to `2^31`).
/// `None` for a negative or non-finite `m` or an exponent outside
/// `-31..=30`. Zero gives multiplier 0, shift 0.
pub fn quantize_multiplier(m: f64) -> Option<Requant> {
    if !m.is_finite() || m < 0.0 {
        return None;
    }
    if m == 0.0 {
        return Some(Requant {
            multiplier: 0,
            shift: 0,
        });
    }
    let (q, mut e) = libm::frexp(m);
    let mut q_fixed = libm::round(q * 2147483648.0) as i64;
    if q_fixed == 1i64 << 31 {
        q_fixed /= 2;
        e += 1;
    }
    if !(-31..=30).contains(&e) {
        // Too small to matter: TFLM flushes such multipliers to zero.
        if e < -31 {
            return Some(Requant {
                multiplier: 0,
                shift: 0,
            });
        }
        return None;
    }
    Some(Requant {
        multiplier: i32::try_from(q_fixed).ok()?,
        shift: e,
    })
}

/// The real value a [`Requant`] stands for.
pub fn requant_value(r: Requant) -> f64 {
    f64::from(r.multiplier) * libm::pow(2.0, f64::from(r.shift - 31))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        // 0.5 * 2^31 / 2^31 = 0.5 -> 3 * 0.5 = 1.5 rounds away from zero.
        let half = quantize_multiplier(0.5).unwrap();
        assert_eq!(
            half,
            Requant {
                multiplier: 1 << 30,
                shift: 0
            }
        );
        assert_eq!(multiply_by_quantized_multiplier(3, half), 2);
        // gemmlowp's nudge rounds a negative tie towards zero.
        assert_eq!(multiply_by_quantized_multiplier(-3, half), -1);
        assert_eq!(multiply_by_quantized_multiplier(-5, half), -2);
        assert_eq!(multiply_by_quantized_multiplier(5, half), 3);
        // 2.0 = 0.5 * 2^2.
        let two = quantize_multiplier(2.0).unwrap();
        assert_eq!(two.shift, 2);
        assert_eq!(multiply_by_quantized_multiplier(1000, two), 2000);
        assert_eq!(rounding_divide_by_pot(5, 1), 3);
        assert_eq!(rounding_divide_by_pot(-5, 1), -3);
        assert_eq!(rounding_divide_by_pot(4, 1), 2);
        assert_eq!(rounding_divide_by_pot(-4, 1), -2);
        assert_eq!(
            saturating_rounding_doubling_high_mul(i32::MIN, i32::MIN),
            i32::MAX
        );
        assert_eq!(quantize_multiplier(0.0).unwrap().multiplier, 0);
        assert!(quantize_multiplier(-1.0).is_none());
        assert!(quantize_multiplier(f64::NAN).is_none());
    }
}
