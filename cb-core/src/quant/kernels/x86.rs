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
//! - convolution ([`dot_rows`], [`dot_short_rows`]): the gathered patch `x`
//!   against each output channel's weight row `w`, contiguous in the blob
//!   (burn's `[out_c, in_c, kh, kw]` is the patch order, so nothing is
//!   repacked). `_mm256_maddubs_epi16(|x|, sign(w, x))` multiplies the
//!   unsigned `|x|` (0..=128: `abs(-128)` is 128 as an unsigned byte) by `w`
//!   negated where `x < 0` and zeroed where `x == 0`, so each product is
//!   `x * w` exactly; negating `w` is exact because weights are never -128
//!   (the plan rejects them, and [`row_sums`] reports any so that the caller
//!   runs the scalar kernel instead). Two products per int16 lane are at most
//!   `2 * 128 * 127 = 32512 < 32767`, so the instruction's saturation never
//!   happens; `_mm256_madd_epi16` with ones widens the pairs to int32. Bytes
//!   a load takes past the end of a row (into the next row) meet zero lanes
//!   of the patch and add nothing. The input zero point is not in these
//!   sums: the caller subtracts `zp * sum(w)` ([`row_sums`]) once per
//!   channel.
//!   A dense layer (weights `[out, in]`) runs the same rows, its input as
//!   the patch.
//!
//! Every function here is `unsafe` only because it must not be called on a
//! CPU without AVX2; the loads read whole fixed-size arrays.

use core::arch::x86_64::{
    __m128i, __m256i, _mm_add_epi32, _mm_and_si128, _mm_cmpgt_epi8, _mm_loadu_si128, _mm_set1_epi8,
    _mm_setr_epi8, _mm_setzero_si128, _mm_storeu_si128, _mm256_abs_epi8, _mm256_add_epi32,
    _mm256_castsi256_si128, _mm256_cmpeq_epi8, _mm256_extracti128_si256, _mm256_hadd_epi32,
    _mm256_loadu_si256, _mm256_madd_epi16, _mm256_maddubs_epi16, _mm256_movemask_epi8,
    _mm256_or_si256, _mm256_permute2x128_si256, _mm256_set_m128i, _mm256_set1_epi8,
    _mm256_set1_epi16, _mm256_setzero_si256, _mm256_sign_epi8, _mm256_storeu_si256,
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

/// The lane sums of eight registers, each taken modulo 2^32.
#[target_feature(enable = "avx2")]
#[inline]
fn sum8(a: [__m256i; 8]) -> [i32; 8] {
    // Per 128-bit half: the half-sums of a[0..4] and of a[4..8].
    let t0 = _mm256_hadd_epi32(_mm256_hadd_epi32(a[0], a[1]), _mm256_hadd_epi32(a[2], a[3]));
    let t1 = _mm256_hadd_epi32(_mm256_hadd_epi32(a[4], a[5]), _mm256_hadd_epi32(a[6], a[7]));
    let lo = _mm256_permute2x128_si256::<0x20>(t0, t1);
    let hi = _mm256_permute2x128_si256::<0x31>(t0, t1);
    store8(_mm256_add_epi32(lo, hi))
}

/// The lane sum of one register, modulo 2^32.
#[target_feature(enable = "avx2")]
#[inline]
fn sum1(a: __m256i) -> i32 {
    store8(a).iter().fold(0i32, |s, &v| s.wrapping_add(v))
}

/// The last `k % 32` bytes of the patch, as two registers: in the first
/// lanes (`front`) and in the last lanes (`back`), zeros elsewhere, each
/// with its absolute values.
struct Tail {
    len: usize,
    front: [__m256i; 2],
    back: [__m256i; 2],
}

impl Tail {
    #[target_feature(enable = "avx2")]
    #[inline]
    fn new(tail: &[i8]) -> Self {
        let mut front = [0i8; LANES];
        let mut back = [0i8; LANES];
        let len = tail.len().min(LANES);
        for (d, &v) in front.iter_mut().zip(tail) {
            *d = v;
        }
        for (d, &v) in back.iter_mut().skip(LANES - len).zip(tail) {
            *d = v;
        }
        let (f, b) = (load32(&front), load32(&back));
        Tail {
            len,
            front: [f, _mm256_abs_epi8(f)],
            back: [b, _mm256_abs_epi8(b)],
        }
    }

    /// `acc` plus the tail of the row whose tail starts at `rows[at..]`: 32
    /// bytes loaded from there (bytes past the row meet zeros of the patch),
    /// or the last 32 bytes of `rows` for the last row, or a zero-padded
    /// copy.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn mac(&self, acc: __m256i, rows: &[u8], at: usize) -> __m256i {
        let [xf, af] = self.front;
        if let Some(w) = rows.get(at..).and_then(|r| r.first_chunk::<LANES>()) {
            return mac32(acc, af, xf, load32(w));
        }
        if at + self.len == rows.len()
            && let Some(w) = rows.last_chunk::<LANES>()
        {
            let [xb, ab] = self.back;
            return mac32(acc, ab, xb, load32(w));
        }
        let w = padded(rows.get(at..).unwrap_or(&[]));
        mac32(acc, af, xf, load32(&w))
    }
}

/// `out[c] = sum_i w_c[i] * x[i]` (modulo 2^32) for the first `out.len()`
/// rows `w_c` of `rows` (`k` bytes each, one after the other), eight rows
/// (then four, then one) at a time against each 32 bytes of `x`, the patch
/// (`k` bytes).
///
/// Rows missing from `rows` leave their outputs alone. Weights must not be
/// -128 (see [`row_sums`]); patches of at most 16 bytes go faster through
/// [`dot_short_rows`].
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn dot_rows(x: &[i8], rows: &[u8], k: usize, out: &mut [i32]) {
    let (xs, xt) = x.as_chunks::<LANES>();
    let full = xs.len() * LANES;
    let has_tail = !xt.is_empty();
    let tail = if has_tail {
        Tail::new(xt)
    } else {
        Tail::new(&[])
    };
    let row = |c: usize| {
        let at = c * k;
        rows.get(at..at + k)
            .map(|r| (r.as_chunks::<LANES>().0, at + full))
    };
    let mut c = 0;
    let mut eights = out.chunks_exact_mut(8);
    for o in &mut eights {
        let (
            Some((w0, t0)),
            Some((w1, t1)),
            Some((w2, t2)),
            Some((w3, t3)),
            Some((w4, t4)),
            Some((w5, t5)),
            Some((w6, t6)),
            Some((w7, t7)),
        ) = (
            row(c),
            row(c + 1),
            row(c + 2),
            row(c + 3),
            row(c + 4),
            row(c + 5),
            row(c + 6),
            row(c + 7),
        )
        else {
            return;
        };
        let mut acc = [_mm256_setzero_si256(); 8];
        let ws = w0
            .iter()
            .zip(w1)
            .zip(w2)
            .zip(w3)
            .zip(w4)
            .zip(w5)
            .zip(w6)
            .zip(w7);
        for (xc, (((((((w0, w1), w2), w3), w4), w5), w6), w7)) in xs.iter().zip(ws) {
            let xv = load32(xc);
            let ax = _mm256_abs_epi8(xv);
            acc[0] = mac32(acc[0], ax, xv, load32(w0));
            acc[1] = mac32(acc[1], ax, xv, load32(w1));
            acc[2] = mac32(acc[2], ax, xv, load32(w2));
            acc[3] = mac32(acc[3], ax, xv, load32(w3));
            acc[4] = mac32(acc[4], ax, xv, load32(w4));
            acc[5] = mac32(acc[5], ax, xv, load32(w5));
            acc[6] = mac32(acc[6], ax, xv, load32(w6));
            acc[7] = mac32(acc[7], ax, xv, load32(w7));
        }
        if has_tail {
            for (a, t) in acc.iter_mut().zip([t0, t1, t2, t3, t4, t5, t6, t7]) {
                *a = tail.mac(*a, rows, t);
            }
        }
        for (o, v) in o.iter_mut().zip(sum8(acc)) {
            *o = v;
        }
        c += 8;
    }
    let mut outs = eights.into_remainder().chunks_exact_mut(4);
    for o in &mut outs {
        let (Some((w0, t0)), Some((w1, t1)), Some((w2, t2)), Some((w3, t3))) =
            (row(c), row(c + 1), row(c + 2), row(c + 3))
        else {
            return;
        };
        let mut acc = [_mm256_setzero_si256(); 4];
        for ((((xc, w0), w1), w2), w3) in xs.iter().zip(w0).zip(w1).zip(w2).zip(w3) {
            let xv = load32(xc);
            let ax = _mm256_abs_epi8(xv);
            acc[0] = mac32(acc[0], ax, xv, load32(w0));
            acc[1] = mac32(acc[1], ax, xv, load32(w1));
            acc[2] = mac32(acc[2], ax, xv, load32(w2));
            acc[3] = mac32(acc[3], ax, xv, load32(w3));
        }
        if has_tail {
            for (a, t) in acc.iter_mut().zip([t0, t1, t2, t3]) {
                *a = tail.mac(*a, rows, t);
            }
        }
        for (o, v) in o.iter_mut().zip(sum4(acc)) {
            *o = v;
        }
        c += 4;
    }
    for o in outs.into_remainder() {
        let Some((ws, t)) = row(c) else {
            return;
        };
        let mut acc = _mm256_setzero_si256();
        for (xc, w) in xs.iter().zip(ws) {
            let xv = load32(xc);
            acc = mac32(acc, _mm256_abs_epi8(xv), xv, load32(w));
        }
        if has_tail {
            acc = tail.mac(acc, rows, t);
        }
        *o = sum1(acc);
        c += 1;
    }
}

/// Bytes per half register.
pub(super) const HALF: usize = 16;

/// [`dot_rows`] for patches of at most 16 bytes (`k <= 16`; the patch is
/// `x[..k]`, the rest of `x` is ignored): two rows per register, each in one
/// 128-bit half against the patch in both halves (zeros past `k`, so the
/// bytes each 16-byte load takes past its row add nothing), and eight rows
/// reduced together. Weights must not be -128, as for [`dot_rows`].
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn dot_short_rows(x: &[i8; HALF], rows: &[u8], k: usize, out: &mut [i32]) {
    // Lanes at or past `k` cleared: index < k.
    let index = _mm_setr_epi8(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    let keep = _mm_cmpgt_epi8(_mm_set1_epi8(k.min(HALF) as i8), index);
    // SAFETY: `x` holds exactly 16 bytes; the load is unaligned.
    let x = _mm_and_si128(unsafe { _mm_loadu_si128(x.as_ptr().cast()) }, keep);
    let xv = _mm256_set_m128i(x, x);
    let ax = _mm256_abs_epi8(xv);
    let zero = _mm256_setzero_si256();
    let n = out.len();
    // Row `c` (when it exists) as 16 bytes from its start.
    let half = |c: usize| -> Option<__m128i> {
        if c >= n {
            return Some(_mm_setzero_si128());
        }
        let at = c * k;
        let row = rows.get(at..at + k)?;
        Some(match rows.get(at..).and_then(|r| r.first_chunk::<HALF>()) {
            Some(b) => load16(b),
            None => {
                let mut b = [0u8; HALF];
                for (d, &v) in b.iter_mut().zip(row) {
                    *d = v;
                }
                load16(&b)
            }
        })
    };
    for (block, o) in out.chunks_mut(8).enumerate() {
        let c = block * 8;
        let mut v = [zero; 4];
        for (j, v) in v.iter_mut().enumerate() {
            let (Some(lo), Some(hi)) = (half(c + 2 * j), half(c + 2 * j + 1)) else {
                return;
            };
            *v = mac32(zero, ax, xv, _mm256_set_m128i(hi, lo));
        }
        // Lanes: rows c + [0, 2, 4, 6, 1, 3, 5, 7].
        let s = store8(_mm256_hadd_epi32(
            _mm256_hadd_epi32(v[0], v[1]),
            _mm256_hadd_epi32(v[2], v[3]),
        ));
        let sums = [s[0], s[4], s[1], s[5], s[2], s[6], s[3], s[7]];
        for (o, &v) in o.iter_mut().zip(&sums) {
            *o = v;
        }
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
