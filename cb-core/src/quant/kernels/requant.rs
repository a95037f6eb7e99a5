//! The output stage of every int8 conv and dense kernel: one int32
//! accumulator to one int8 output with its channel's multiplier and shift.

use crate::blob::Requant;
use crate::error::{Error, Result};
use crate::quant::fixed::multiply_by_quantized_multiplier;
#[cfg(target_arch = "x86_64")]
use crate::quant::fixed::multiply_by_quantized_multiplier_inlined;
use crate::quant::linear::QLinear;

/// `clamp(acc * M[channel] + out_zp, -128, 127)` with TFLM's rounding
/// ([`multiply_by_quantized_multiplier`]) and a saturating zero-point add.
pub(super) fn requant(acc: i32, lin: &QLinear<'_>, channel: usize) -> Result<i8> {
    let r = params(lin, channel)?;
    Ok(to_int8(
        multiply_by_quantized_multiplier(acc, r),
        lin.out_zp,
    ))
}

/// The multiplier and shift of `channel`.
#[inline]
pub(super) fn params(lin: &QLinear<'_>, channel: usize) -> Result<Requant> {
    Ok(Requant {
        multiplier: lin.multiplier.get(channel).ok_or(Error::KernelLength {
            what: "int8 requantisation multiplier",
        })?,
        shift: lin.shift.get(channel).ok_or(Error::KernelLength {
            what: "int8 requantisation shift",
        })?,
    })
}

/// [`requant`] before its int8 clamp ([`clamp_int8`]), with the channel's
/// parameters already read and the rescale inlined, for the AVX2 kernels'
/// output loops: the same arithmetic, from the same definitions. (They
/// clamp in a separate loop, which compiles to vector saturation instead of
/// a branch per output: saturated outputs are common and unpredictable.)
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(super) fn rescale(acc: i32, r: Requant, out_zp: i32) -> i32 {
    add_zero_point(multiply_by_quantized_multiplier_inlined(acc, r), out_zp)
}

/// The zero point added (saturating) and the int8 clamp.
#[inline(always)]
fn to_int8(v: i32, out_zp: i32) -> i8 {
    clamp_int8(add_zero_point(v, out_zp))
}

/// The saturating zero-point add of the output stage.
#[inline(always)]
fn add_zero_point(v: i32, out_zp: i32) -> i32 {
    v.saturating_add(out_zp)
}

/// The int8 clamp of the output stage.
#[inline(always)]
pub(super) fn clamp_int8(v: i32) -> i8 {
    v.clamp(-128, 127) as i8
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quant::kernels::testing::{Fixture, oracle};

    #[test]
    fn matches_the_oracle_per_channel_and_saturates() {
        // Channel 0 halves, channel 1 multiplies by 100 (saturates), channel 2
        // is the zero multiplier (everything maps to the zero point).
        let f = Fixture::new(&[], &[0, 0, 0], &[0.5, 100.0, 0.0], 0, -7);
        let lin = f.lin();
        for acc in [-100_000, -300, -3, -1, 0, 1, 3, 255, 300, 100_000] {
            for c in 0..3 {
                assert_eq!(
                    requant(acc, &lin, c).unwrap(),
                    oracle(i64::from(acc), f.requant(c), -7),
                    "acc {acc} channel {c}"
                );
            }
        }
        assert_eq!(requant(100_000, &lin, 1).unwrap(), 127);
        assert_eq!(requant(-100_000, &lin, 1).unwrap(), -128);
        assert_eq!(requant(12_345, &lin, 2).unwrap(), -7);
        // gemmlowp rounding: 3 * 0.5 = 1.5 -> 2, -3 * 0.5 = -1.5 -> -1.
        assert_eq!(requant(3, &lin, 0).unwrap(), 2 - 7);
        assert_eq!(requant(-3, &lin, 0).unwrap(), -1 - 7);
    }

    #[test]
    fn the_zero_point_add_saturates_before_the_clamp() {
        let f = Fixture::new(&[], &[0], &[1.0], 0, 127);
        assert_eq!(requant(i32::MAX, &f.lin(), 0).unwrap(), 127);
        let f = Fixture::new(&[], &[0], &[1.0], 0, -128);
        assert_eq!(requant(i32::MIN, &f.lin(), 0).unwrap(), -128);
    }

    #[test]
    fn a_channel_past_the_tensors_is_a_kernel_length_error() {
        let f = Fixture::new(&[], &[0, 0], &[1.0, 1.0], 0, 0);
        assert_eq!(
            requant(1, &f.lin(), 2),
            Err(Error::KernelLength {
                what: "int8 requantisation multiplier"
            })
        );
    }
}
