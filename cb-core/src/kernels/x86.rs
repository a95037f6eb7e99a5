//! The AVX2 + FMA versions of the f32 hot loops ([`crate::simd`] picks
//! them at run time). Each computes what its portable twin in
//! [`super::gemm`] or [`super::dense`] computes, in the same order, with one
//! rounding per multiply-add; the tests run both on the same inputs.
//!
//! Every function here is `unsafe` only because it must not be called on a
//! CPU without AVX2 and FMA; the loads and stores read and write whole
//! fixed-size arrays.

use core::arch::x86_64::{
    __m256, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_set1_ps, _mm256_setzero_ps, _mm256_storeu_ps,
};

use super::panel::{MR, NR};

/// Eight lanes from `v[at..at + 8]` of a 16-lane row.
#[inline(always)]
fn load(v: &[f32; NR], at: usize) -> __m256 {
    let half = if at == 0 { &v[..8] } else { &v[8..] };
    // SAFETY: `half` holds exactly 8 floats; the load is unaligned.
    unsafe { _mm256_loadu_ps(half.as_ptr()) }
}

/// The 16 lanes of two registers as an array.
#[inline(always)]
fn store(lo: __m256, hi: __m256) -> [f32; NR] {
    let mut out = [0.0f32; NR];
    let (a, b) = out.split_at_mut(8);
    // SAFETY: `a` and `b` hold exactly 8 floats each.
    unsafe {
        _mm256_storeu_ps(a.as_mut_ptr(), lo);
        _mm256_storeu_ps(b.as_mut_ptr(), hi);
    }
    out
}

/// Four rows of `A` against every panel: [`super::gemm`]'s `tile4`.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn tile4(
    a: [(&[[u8; 4]], f32); MR],
    packed: &[[f32; NR]],
    k: usize,
    n: usize,
    mut out: [&mut [f32]; MR],
) {
    let [(a0, b0), (a1, b1), (a2, b2), (a3, b3)] = a;
    for (q, panel) in packed.chunks_exact(k).enumerate() {
        let c0 = q * NR;
        if c0 >= n {
            break;
        }
        let mut acc = [b0, b1, b2, b3].map(|b| [_mm256_set1_ps(b), _mm256_set1_ps(b)]);
        for ((((bv, w0), w1), w2), w3) in panel.iter().zip(a0).zip(a1).zip(a2).zip(a3) {
            let (lo, hi) = (load(bv, 0), load(bv, 8));
            for (acc_row, w) in acc.iter_mut().zip([w0, w1, w2, w3]) {
                let wv = _mm256_set1_ps(f32::from_le_bytes(*w));
                acc_row[0] = _mm256_fmadd_ps(wv, lo, acc_row[0]);
                acc_row[1] = _mm256_fmadd_ps(wv, hi, acc_row[1]);
            }
        }
        for (dst, acc_row) in out.iter_mut().zip(&acc) {
            let row = store(acc_row[0], acc_row[1]);
            if let Some(d) = dst.get_mut(c0..) {
                for (o, v) in d.iter_mut().zip(&row) {
                    *o = *v;
                }
            }
        }
    }
}

/// One row of `A` against every panel: [`super::gemm`]'s `tile1`.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn tile1(
    a: &[[u8; 4]],
    bias: f32,
    packed: &[[f32; NR]],
    k: usize,
    out: &mut [f32],
) {
    for (panel, dst) in packed.chunks_exact(k).zip(out.chunks_mut(NR)) {
        let (mut lo, mut hi) = (_mm256_set1_ps(bias), _mm256_set1_ps(bias));
        for (bv, w) in panel.iter().zip(a) {
            let wv = _mm256_set1_ps(f32::from_le_bytes(*w));
            lo = _mm256_fmadd_ps(wv, load(bv, 0), lo);
            hi = _mm256_fmadd_ps(wv, load(bv, 8), hi);
        }
        for (o, v) in dst.iter_mut().zip(&store(lo, hi)) {
            *o = *v;
        }
    }
}

/// Eight weights of a row as a register.
#[inline(always)]
fn load_words(w: &[[u8; 4]; 8]) -> __m256 {
    let mut v = [0.0f32; 8];
    for (x, b) in v.iter_mut().zip(w) {
        *x = f32::from_le_bytes(*b);
    }
    // SAFETY: `v` holds exactly 8 floats.
    unsafe { _mm256_loadu_ps(v.as_ptr()) }
}

/// One block of 32 outputs of a dense layer: `acc[j] = init[j] + sum_i
/// x[i] * row_i[c0 + j]` over the rows whose input is non-zero, as
/// [`super::dense`]'s portable loop.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn dense_block32<'w>(
    x: &[f32],
    rows: impl Iterator<Item = &'w [[u8; 4]]>,
    c0: usize,
    init: &[f32; 32],
) -> [f32; 32] {
    let mut acc = [_mm256_setzero_ps(); 4];
    for (a, b) in acc.iter_mut().zip(init.as_chunks::<8>().0) {
        // SAFETY: `b` holds exactly 8 floats.
        *a = unsafe { _mm256_loadu_ps(b.as_ptr()) };
    }
    for (&xi, row) in x.iter().zip(rows) {
        if xi == 0.0 {
            continue;
        }
        let Some(ws) = row.get(c0..c0 + 32) else {
            continue;
        };
        let xv = _mm256_set1_ps(xi);
        for (a, w) in acc.iter_mut().zip(ws.as_chunks::<8>().0) {
            *a = _mm256_fmadd_ps(xv, load_words(w), *a);
        }
    }
    let mut out = [0.0f32; 32];
    for (dst, a) in out.chunks_exact_mut(8).zip(acc) {
        // SAFETY: `dst` holds exactly 8 floats.
        unsafe { _mm256_storeu_ps(dst.as_mut_ptr(), a) };
    }
    out
}
