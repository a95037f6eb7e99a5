//! The AVX2 versions of the int8 multiply-accumulate loops ([`crate::simd`]
//! picks them at run time). They compute int32 sums only; the bias, the
//! input zero point and the requantisation are added by the callers in
//! [`super::conv2d`] and [`super::dense`], with the scalar code the portable
//! kernels use.
//!
//! # Exactness
//!
//! Every intermediate value fits its lane, so each sum is the exact integer
//! sum taken modulo 2^32, which is what the scalar kernels' wrapping int32
//! accumulators hold (integer addition modulo 2^32 does not depend on the
//! order of the terms):
//!
//! - convolution: `_mm256_maddubs_epi16(|x|, sign(w, x))` multiplies the
//!   unsigned `|x|` (0..=128, `abs(-128)` is 128 as an unsigned byte) by `w`
//!   negated where `x < 0` and zeroed where `x == 0`, so each product is
//!   `x * w` exactly; negating `w` is exact because weights are never -128
//!   (the plan rejects them, and [`row_sums`] reports any so that the caller
//!   runs the scalar kernel instead). Two products per int16 lane are at most
//!   `2 * 128 * 127 = 32512 < 32767`, so the instruction's saturation never
//!   happens; `_mm256_madd_epi16` with ones widens the pairs to int32.
//! - dense: the weights are sign-extended to int16 and multiplied by
//!   `x - zp` (in -255..=255 for an int8 zero point) with `_mm256_madd_epi16`,
//!   whose other operand is zero in every second lane: one exact product per
//!   int32 lane, even outputs in one register and odd outputs in another.
//!
//! Every function here is `unsafe` only because it must not be called on a
//! CPU without AVX2; the loads read whole fixed-size arrays.

use core::arch::x86_64::{
    __m128i, __m256i, _mm_add_epi32, _mm_loadu_si128, _mm_storeu_si128, _mm256_abs_epi8,
    _mm256_add_epi32, _mm256_castsi256_si128, _mm256_cmpeq_epi8, _mm256_cvtepi8_epi16,
    _mm256_extracti128_si256, _mm256_hadd_epi32, _mm256_loadu_si256, _mm256_madd_epi16,
    _mm256_maddubs_epi16, _mm256_movemask_epi8, _mm256_or_si256, _mm256_set1_epi8,
    _mm256_set1_epi16, _mm256_set1_epi32, _mm256_setzero_si256, _mm256_sign_epi8,
    _mm256_slli_epi32, _mm256_storeu_si256,
};

/// Bytes per register.
const LANES: usize = 32;

/// 32 bytes as a register.
#[inline(always)]
fn load32<T>(b: &[T; LANES]) -> __m256i
where
    T: Byte,
{
    // SAFETY: `b` holds exactly 32 one-byte elements; the load is unaligned.
    unsafe { _mm256_loadu_si256(b.as_ptr().cast()) }
}

/// 16 bytes as a register.
#[inline(always)]
fn load16(b: &[u8; 16]) -> __m128i {
    // SAFETY: `b` holds exactly 16 bytes; the load is unaligned.
    unsafe { _mm_loadu_si128(b.as_ptr().cast()) }
}

/// The eight int32 lanes of a register.
#[inline(always)]
fn store8(v: __m256i) -> [i32; 8] {
    let mut out = [0i32; 8];
    // SAFETY: `out` holds exactly 32 bytes; the store is unaligned.
    unsafe { _mm256_storeu_si256(out.as_mut_ptr().cast(), v) };
    out
}

/// One-byte element types (`u8` weights, `i8` activations).
trait Byte: Copy + Default {}
impl Byte for u8 {}
impl Byte for i8 {}

/// The tail of a row past its last full 32 bytes, zero-padded to 32.
#[inline(always)]
fn padded<T: Byte>(tail: &[T]) -> [T; LANES] {
    let mut buf = [T::default(); LANES];
    for (b, &v) in buf.iter_mut().zip(tail) {
        *b = v;
    }
    buf
}

/// `acc += x * w` on 32 bytes: see the module docs.
#[target_feature(enable = "avx2")]
#[inline]
fn mac32(acc: __m256i, ax: __m256i, x: __m256i, w: __m256i) -> __m256i {
    let p = _mm256_maddubs_epi16(ax, _mm256_sign_epi8(w, x));
    _mm256_add_epi32(acc, _mm256_madd_epi16(p, _mm256_set1_epi16(1)))
}

/// The lane sums of four registers, each taken modulo 2^32.
#[target_feature(enable = "avx2")]
#[inline]
fn sum4(a: [__m256i; 4]) -> [i32; 4] {
    let s = _mm256_hadd_epi32(_mm256_hadd_epi32(a[0], a[1]), _mm256_hadd_epi32(a[2], a[3]));
    let v = _mm_add_epi32(_mm256_castsi256_si128(s), _mm256_extracti128_si256::<1>(s));
    let mut out = [0i32; 4];
    // SAFETY: `out` holds exactly 16 bytes; the store is unaligned.
    unsafe { _mm_storeu_si128(out.as_mut_ptr().cast(), v) };
    out
}

/// The lane sum of one register, modulo 2^32.
#[target_feature(enable = "avx2")]
#[inline]
fn sum1(a: __m256i) -> i32 {
    store8(a).iter().fold(0i32, |s, &v| s.wrapping_add(v))
}

/// `out[c] = sum_i w_c[i] * x[i]` (modulo 2^32) for every `k`-byte row `w_c`
/// of `rows`, four rows at a time against each 32 bytes of `x`.
///
/// `x` is the gathered patch (`k` bytes); rows past `out.len()` and a short
/// last row are ignored. Weights must not be -128 (see [`row_sums`]).
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn dot_rows(x: &[i8], rows: &[u8], k: usize, out: &mut [i32]) {
    if k == 0 {
        out.fill(0);
        return;
    }
    let (xs, xt) = x.as_chunks::<LANES>();
    let xt = padded(xt);
    let (xt, axt) = (load32(&xt), _mm256_abs_epi8(load32(&xt)));
    let has_tail = k % LANES != 0;
    let mut rows = rows.chunks_exact(k);
    let mut outs = out.chunks_exact_mut(4);
    for o in &mut outs {
        let (Some(r0), Some(r1), Some(r2), Some(r3)) =
            (rows.next(), rows.next(), rows.next(), rows.next())
        else {
            return;
        };
        let [c0, c1, c2, c3] = [r0, r1, r2, r3].map(|r| r.as_chunks::<LANES>());
        let mut acc = [_mm256_setzero_si256(); 4];
        for ((((xc, w0), w1), w2), w3) in xs.iter().zip(c0.0).zip(c1.0).zip(c2.0).zip(c3.0) {
            let xv = load32(xc);
            let ax = _mm256_abs_epi8(xv);
            acc[0] = mac32(acc[0], ax, xv, load32(w0));
            acc[1] = mac32(acc[1], ax, xv, load32(w1));
            acc[2] = mac32(acc[2], ax, xv, load32(w2));
            acc[3] = mac32(acc[3], ax, xv, load32(w3));
        }
        if has_tail {
            for (a, c) in acc.iter_mut().zip([c0.1, c1.1, c2.1, c3.1]) {
                *a = mac32(*a, axt, xt, load32(&padded(c)));
            }
        }
        o.copy_from_slice(&sum4(acc));
    }
    for (row, o) in rows.zip(outs.into_remainder()) {
        let (ws, wt) = row.as_chunks::<LANES>();
        let mut acc = _mm256_setzero_si256();
        for (xc, w) in xs.iter().zip(ws) {
            let xv = load32(xc);
            acc = mac32(acc, _mm256_abs_epi8(xv), xv, load32(w));
        }
        if has_tail {
            acc = mac32(acc, axt, xt, load32(&padded(wt)));
        }
        *o = sum1(acc);
    }
}

/// `sums[c] = sum_i w_c[i]` (modulo 2^32) for every `k`-byte row of `rows`;
/// returns whether any weight of those rows is -128 ([`dot_rows`] cannot
/// take it).
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn row_sums(rows: &[u8], k: usize, sums: &mut [i32]) -> bool {
    if k == 0 {
        sums.fill(0);
        return false;
    }
    let ones8 = _mm256_set1_epi8(1);
    let ones16 = _mm256_set1_epi16(1);
    let min = _mm256_set1_epi8(i8::MIN);
    let mut seen = _mm256_setzero_si256();
    for (row, s) in rows.chunks_exact(k).zip(sums.iter_mut()) {
        let (ws, wt) = row.as_chunks::<LANES>();
        let tail = padded(wt);
        let mut acc = _mm256_setzero_si256();
        for w in ws.iter().chain(core::iter::once(&tail)) {
            let wv = load32(w);
            seen = _mm256_or_si256(seen, _mm256_cmpeq_epi8(wv, min));
            // Pairs of weights, at most 2 * 127 in magnitude.
            let pairs = _mm256_maddubs_epi16(ones8, wv);
            acc = _mm256_add_epi32(acc, _mm256_madd_epi16(pairs, ones16));
        }
        *s = sum1(acc);
    }
    _mm256_movemask_epi8(seen) != 0
}

/// Outputs per 16-byte weight load.
pub(super) const DENSE_LANES: usize = 16;

/// `acc[v][j] = sum_i w[i * outputs + o0 + 16 v + j] * (x[i] - zp)` (modulo
/// 2^32) for `v < V`, `j < 16`: `16 V` outputs of a dense layer from `o0`
/// on, every input row streaming past.
///
/// Lanes past the end of a row read the next row's weights (whatever they
/// are: the caller ignores those outputs), or zeros past the end of `w`.
/// `zp` must be an int8 zero point (so `x - zp` fits in int16 with room for
/// the products).
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn dense_block<const V: usize>(
    x: &[i8],
    zp: i32,
    w: &[u8],
    outputs: usize,
    o0: usize,
) -> [[i32; DENSE_LANES]; V] {
    let mut even = [_mm256_setzero_si256(); V];
    let mut odd = [_mm256_setzero_si256(); V];
    for (i, &xi) in x.iter().enumerate() {
        // x - zp in -255..=255, in the low int16 of each int32 lane.
        let d = (i32::from(xi) - zp) & 0xffff;
        let lo = _mm256_set1_epi32(d);
        let hi = _mm256_slli_epi32::<16>(lo);
        let start = i * outputs + o0;
        let buf: [[u8; DENSE_LANES]; V];
        let chunks: &[[u8; DENSE_LANES]] = match w.get(start..start + DENSE_LANES * V) {
            Some(row) => row.as_chunks::<DENSE_LANES>().0,
            None => {
                // The last rows: zeros past the end of the weights.
                let tail = w.get(start..).unwrap_or(&[]);
                let mut b = [[0u8; DENSE_LANES]; V];
                for (d, &s) in b.as_flattened_mut().iter_mut().zip(tail) {
                    *d = s;
                }
                buf = b;
                &buf
            }
        };
        for ((e, o), b) in even.iter_mut().zip(odd.iter_mut()).zip(chunks) {
            let w16 = _mm256_cvtepi8_epi16(load16(b));
            *e = _mm256_add_epi32(*e, _mm256_madd_epi16(w16, lo));
            *o = _mm256_add_epi32(*o, _mm256_madd_epi16(w16, hi));
        }
    }
    let mut out = [[0i32; DENSE_LANES]; V];
    for ((o, e), d) in out.iter_mut().zip(even).zip(odd) {
        for (pair, (e, d)) in o.chunks_exact_mut(2).zip(store8(e).into_iter().zip(store8(d))) {
            pair.copy_from_slice(&[e, d]);
        }
    }
    out
}
