//! The int8 output stage on AVX2: TFLM's `MultiplyByQuantizedMultiplier`
//! and the output zero point on eight accumulators at once, for a channel
//! whose shift is a right shift and whose multiplier is not `i32::MIN` (what
//! a layer's output scale gives in practice; the callers run the scalar
//! stage of [`super::requant`] on any other channel).
//!
//! # Exactness
//!
//! - gemmlowp's `SaturatingRoundingDoublingHighMul(a, M)` (nudge `2^30`, or
//!   `1 - 2^30` for a negative product, then a division by `2^31`
//!   truncating towards zero) is `floor((a M + 2^30) / 2^31)` for either
//!   sign of the product (for `a M = -n < 0` both are
//!   `-floor((n + 2^30 - 1) / 2^31)`), and never saturates for
//!   `M != i32::MIN`. The 64-bit
//!   product of `_mm256_mul_epi32` plus `2^30` cannot overflow, and the low
//!   32 bits of its arithmetic shift by 31 are those of its logical shift.
//! - `RoundingDivideByPOT(x, e)` is computed as TFLM writes it: `(x >> e) +
//!   (remainder > threshold)` with `remainder = x & (2^e - 1)` and
//!   `threshold = ((2^e - 1) >> 1) + (x < 0)`.
//! - The zero point is added after clamping to `[-2^16, 2^16]`: with an int8
//!   zero point that sum cannot overflow, and it clamps to the same int8 as
//!   TFLM's saturating add.

use core::arch::x86_64::{
    _mm_cvtsi32_si128, _mm256_add_epi32, _mm256_add_epi64, _mm256_and_si256, _mm256_blend_epi32,
    _mm256_cmpgt_epi32, _mm256_loadu_si256, _mm256_max_epi32, _mm256_min_epi32, _mm256_mul_epi32,
    _mm256_set1_epi32, _mm256_set1_epi64x, _mm256_slli_epi64, _mm256_sra_epi32, _mm256_srli_epi32,
    _mm256_srli_epi64, _mm256_storeu_si256, _mm256_sub_epi32,
};

use crate::blob::Requant;

/// Accumulators per register.
pub(super) const LANES: usize = 8;

/// `out[i] = clamp(MultiplyByQuantizedMultiplier(bias + acc[i], r), -2^16,
/// 2^16) + out_zp` (the caller clamps to int8), or `None` (nothing written)
/// where this form does not apply: a left shift, an `i32::MIN`
/// multiplier, or a zero point outside int8.
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn rescale<const N: usize>(
    acc: &[[i32; LANES]; N],
    bias: i32,
    r: Requant,
    out_zp: i32,
) -> Option<[[i32; LANES]; N]> {
    if r.shift > 0 || r.multiplier == i32::MIN || !(-128..=127).contains(&out_zp) {
        return None;
    }
    let e = r.shift.saturating_neg().clamp(0, 31);
    let mask = ((1i64 << e) - 1) as i32;
    let count = _mm_cvtsi32_si128(e);
    let m = _mm256_set1_epi32(r.multiplier);
    let nudge = _mm256_set1_epi64x(1 << 30);
    let b = _mm256_set1_epi32(bias);
    let maskv = _mm256_set1_epi32(mask);
    let half = _mm256_set1_epi32(mask >> 1);
    let (lo, hi) = (_mm256_set1_epi32(-(1 << 16)), _mm256_set1_epi32(1 << 16));
    let zp = _mm256_set1_epi32(out_zp);
    let mut out = [[0i32; LANES]; N];
    for (o, a) in out.iter_mut().zip(acc) {
        // SAFETY: `a` holds exactly 32 bytes; the load is unaligned.
        let x = _mm256_add_epi32(unsafe { _mm256_loadu_si256(a.as_ptr().cast()) }, b);
        // The high product of each lane: even lanes in place, odd lanes
        // moved down for the multiply and back up after.
        let even = _mm256_srli_epi64::<31>(_mm256_add_epi64(_mm256_mul_epi32(x, m), nudge));
        let odd = _mm256_mul_epi32(_mm256_srli_epi64::<32>(x), m);
        let odd = _mm256_slli_epi64::<1>(_mm256_add_epi64(odd, nudge));
        let high = _mm256_blend_epi32::<0b1010_1010>(even, odd);
        // RoundingDivideByPOT(high, e)
        let remainder = _mm256_and_si256(high, maskv);
        let threshold = _mm256_add_epi32(half, _mm256_srli_epi32::<31>(high));
        let up = _mm256_cmpgt_epi32(remainder, threshold);
        let q = _mm256_sub_epi32(_mm256_sra_epi32(high, count), up);
        let v = _mm256_add_epi32(_mm256_min_epi32(_mm256_max_epi32(q, lo), hi), zp);
        // SAFETY: `o` holds exactly 32 bytes; the store is unaligned.
        unsafe { _mm256_storeu_si256(o.as_mut_ptr().cast(), v) };
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::quant::kernels::requant::requant;
    use crate::quant::kernels::testing::{Fixture, Int8s, edge_accumulators};
    use std::vec::Vec;

    #[test]
    fn the_vector_stage_is_the_scalar_one_bit_for_bit() {
        if crate::simd::detected() < crate::simd::Level::Avx2Fma {
            return;
        }
        // Right shifts of every size, a left shift (no vector form), the
        // zero multiplier; biases and accumulators at and around every edge,
        // wrapping sums included.
        let scales = [
            0.999, 0.5, 0.3, 1e-2, 3.7e-3, 1e-4, 6e-7, 1e-9, 4.2, 0.0, 0.75, 6e-10, 3e-10,
        ];
        assert_eq!(
            crate::quant::fixed::quantize_multiplier(3e-10).map(|r| r.shift),
            Some(-31)
        );
        let mut g = Int8s::new(9);
        let mut accs = edge_accumulators(&mut g, 4_000);
        accs.resize(accs.len().div_ceil(LANES) * LANES, 7);
        let blocks: Vec<[[i32; LANES]; 1]> = accs
            .chunks_exact(LANES)
            .map(|c| [c.try_into().unwrap()])
            .collect();
        for out_zp in [-128, -3, 0, 127, 300] {
            for bias in [0, -1000, 1 << 29, i32::MIN] {
                let f = Fixture::new(&[], &[bias; 13], &scales, 0, out_zp);
                let lin = f.lin();
                for (c, &scale) in scales.iter().enumerate() {
                    let r = f.requant(c);
                    let vector = blocks
                        .iter()
                        // SAFETY: checked above that the CPU has AVX2.
                        .map(|b| unsafe { rescale(b, bias, r, out_zp) })
                        .collect::<Option<Vec<_>>>();
                    let applies = scale < 1.0 && (-128..=127).contains(&out_zp);
                    assert_eq!(vector.is_some(), applies, "scale {scale}, zp {out_zp}");
                    let Some(vector) = vector else { continue };
                    for (block, v) in blocks.iter().zip(&vector) {
                        for (&a, &v) in block[0].iter().zip(&v[0]) {
                            let want = requant(a.wrapping_add(bias), &lin, c).unwrap();
                            assert_eq!(
                                v.clamp(-128, 127) as i8,
                                want,
                                "acc {a}, bias {bias}, scale {scale}, zp {out_zp}"
                            );
                        }
                    }
                }
            }
        }
    }
}
