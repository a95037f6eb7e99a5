//! The VNNI multiply-accumulate blocks of the int8 kernels
//! ([`crate::simd::Level::Avx512Vnni`] and [`crate::simd::Level::AvxVnni`]:
//! the same code on the EVEX and on the VEX encoding of `vpdpbusd`, one
//! macro, [`Vnni`] picks one): for the convolution, four output
//! positions against four output channels, so that every weight load feeds
//! four `vpdpbusd` and every patch load four ([`dot_block`]); for a dense
//! layer (one position), the input against four weight rows, each row's
//! weight sum beside its product ([`dot_rows`]).
//!
//! # Exactness
//!
//! `vpdpbusd` multiplies unsigned bytes by signed bytes and adds each group
//! of four products to an int32 lane, without saturation, modulo 2^32. The
//! patch is passed as `u = x + 128` (0..=255, `x` XOR 0x80), so each lane
//! sums `w * (x + 128)` exactly; the caller takes `128 * sum(w)` back out of
//! the bias, once per channel. Any int8 weight works, -128 included. Bytes
//! past the patch's end hold 0, so the weights a load takes there (the next
//! row's, or zeros of a padded copy) add nothing.
//!
//! The kernels ([`dot_block`], [`dot_rows`]) are `unsafe` only because
//! they must not be called with an encoding this CPU lacks (EVEX: AVX2,
//! AVX-512F, AVX-512VL and AVX-512 VNNI; VEX: AVX2 and AVX-VNNI); their
//! helpers are inlined into them.

pub(crate) use crate::simd::Vnni;
use core::arch::x86_64::{
    __m256i, _mm_add_epi32, _mm_storeu_si128, _mm256_castsi256_si128, _mm256_dpbusd_avx_epi32,
    _mm256_dpbusd_epi32, _mm256_extracti128_si256, _mm256_hadd_epi32, _mm256_loadu_si256,
    _mm256_set1_epi8, _mm256_setzero_si256,
};

/// Bytes per register.
pub(super) const LANES: usize = 32;

/// Positions (and channels) per block.
pub(super) const BLOCK: usize = 4;

/// 32 bytes as a register.
#[inline(always)]
fn load(b: &[u8; LANES]) -> __m256i {
    // SAFETY: `b` holds exactly 32 bytes; the load is unaligned.
    unsafe { _mm256_loadu_si256(b.as_ptr().cast()) }
}

/// The whole 32-byte chunks of `s`.
#[inline(always)]
fn chunks(s: &[u8]) -> &[[u8; LANES]] {
    s.as_chunks::<LANES>().0
}

/// The lane sums of four registers, each taken modulo 2^32.
#[target_feature(enable = "avx2")]
#[inline]
fn sum4(a: [__m256i; BLOCK]) -> [i32; BLOCK] {
    let s = _mm256_hadd_epi32(_mm256_hadd_epi32(a[0], a[1]), _mm256_hadd_epi32(a[2], a[3]));
    let v = _mm_add_epi32(_mm256_castsi256_si128(s), _mm256_extracti128_si256::<1>(s));
    let mut out = [0i32; BLOCK];
    // SAFETY: `out` holds exactly 16 bytes; the store is unaligned.
    unsafe { _mm_storeu_si128(out.as_mut_ptr().cast(), v) };
    out
}

/// The kernel on one encoding of `vpdpbusd`: `$dpbusd` is the
/// intrinsic, `$features` what it needs.
macro_rules! vnni_kernels {
    ($features:literal, $dpbusd:ident, $dot_block:ident, $dot_rows:ident) => {
        /// `(sum_i u[i] * w[r][i], sum_i w[r][i])` (modulo 2^32) for the four
        /// rows `w[r]`, `u` unsigned and `w` signed bytes, over the whole
        /// 32-byte chunks the shortest of the five slices holds: each chunk
        /// of `u` is loaded once for the four rows, and each row chunk meets
        /// `u` and a register of ones in one `vpdpbusd` each.
        ///
        /// # Safety
        /// The CPU must support the features of the encoding.
        #[target_feature(enable = $features)]
        unsafe fn $dot_rows(u: &[u8], w: [&[u8]; BLOCK]) -> ([i32; BLOCK], [i32; BLOCK]) {
            let [w0, w1, w2, w3] = w;
            let (w0, w1, w2, w3) = (chunks(w0), chunks(w1), chunks(w2), chunks(w3));
            let z = _mm256_setzero_si256();
            let ones = _mm256_set1_epi8(1);
            let (mut acc, mut sum) = ([z; BLOCK], [z; BLOCK]);
            let ws = w0.iter().zip(w1).zip(w2).zip(w3);
            for (u, (((w0, w1), w2), w3)) in chunks(u).iter().zip(ws) {
                let u = load(u);
                for ((a, s), w) in acc.iter_mut().zip(sum.iter_mut()).zip([w0, w1, w2, w3]) {
                    let w = load(w);
                    *a = $dpbusd(*a, u, w);
                    *s = $dpbusd(*s, ones, w);
                }
            }
            (sum4(acc), sum4(sum))
        }

        /// `out[j][r] = sum_i u[j][i] * w[r][i]` (modulo 2^32), `u` unsigned and
        /// `w` signed bytes, over the whole 32-byte chunks the shortest of the
        /// eight slices holds (the caller passes slices of one length, a multiple
        /// of 32).
        ///
        /// # Safety
        /// The CPU must support the features of the encoding.
        #[target_feature(enable = $features)]
        unsafe fn $dot_block(u: [&[u8]; BLOCK], w: [&[u8]; BLOCK]) -> [[i32; BLOCK]; BLOCK] {
            let [u0, u1, u2, u3] = u;
            let [w0, w1, w2, w3] = w;
            let (u0, u1, u2, u3) = (chunks(u0), chunks(u1), chunks(u2), chunks(u3));
            let (w0, w1, w2, w3) = (chunks(w0), chunks(w1), chunks(w2), chunks(w3));
            let z = _mm256_setzero_si256();
            let mut acc = [[z; BLOCK]; BLOCK];
            let us = u0.iter().zip(u1).zip(u2).zip(u3);
            let ws = w0.iter().zip(w1).zip(w2).zip(w3);
            for ((((u0, u1), u2), u3), (((w0, w1), w2), w3)) in us.zip(ws) {
                let u = [load(u0), load(u1), load(u2), load(u3)];
                for (r, w) in [w0, w1, w2, w3].into_iter().enumerate() {
                    let w = load(w);
                    for (a, &u) in acc.iter_mut().zip(&u) {
                        if let Some(a) = a.get_mut(r) {
                            *a = $dpbusd(*a, u, w);
                        }
                    }
                }
            }
            let mut out = [[0i32; BLOCK]; BLOCK];
            for (o, a) in out.iter_mut().zip(acc) {
                *o = sum4(a);
            }
            out
        }
    };
}

vnni_kernels!(
    "avx2,avx512f,avx512vl,avx512vnni",
    _mm256_dpbusd_epi32,
    dot_block_evex,
    dot_rows_evex
);
vnni_kernels!(
    "avx2,avxvnni",
    _mm256_dpbusd_avx_epi32,
    dot_block_vex,
    dot_rows_vex
);

/// `out[j][r] = sum_i u[j][i] * w[r][i]` (modulo 2^32), `u` unsigned and
/// `w` signed bytes, over the whole 32-byte chunks the shortest of the
/// eight slices holds, on the encoding `enc`.
///
/// # Safety
/// The CPU must support `enc` ([`crate::simd::vnni`] says which it has).
#[inline(always)]
pub(super) unsafe fn dot_block(
    enc: Vnni,
    u: [&[u8]; BLOCK],
    w: [&[u8]; BLOCK],
) -> [[i32; BLOCK]; BLOCK] {
    // SAFETY: the caller's.
    unsafe {
        match enc {
            Vnni::Evex => dot_block_evex(u, w),
            Vnni::Vex => dot_block_vex(u, w),
        }
    }
}

/// For a dense layer (one position): `(sum_i u[i] * w[r][i], sum_i
/// w[r][i])` for four weight rows, over the whole 32-byte chunks the
/// shortest of the five slices holds, on the encoding `enc`.
///
/// # Safety
/// The CPU must support `enc` ([`crate::simd::vnni`] says which it has).
#[inline(always)]
pub(super) unsafe fn dot_rows(
    enc: Vnni,
    u: &[u8],
    w: [&[u8]; BLOCK],
) -> ([i32; BLOCK], [i32; BLOCK]) {
    // SAFETY: the caller's.
    unsafe {
        match enc {
            Vnni::Evex => dot_rows_evex(u, w),
            Vnni::Vex => dot_rows_vex(u, w),
        }
    }
}
