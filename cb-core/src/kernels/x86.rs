//! The AVX2 + FMA versions of the f32 hot loops ([`crate::simd`] picks
//! them at run time). Each computes what its portable twin in
//! [`super::gemm`] or [`super::dense`] computes, in the same order, with one
//! rounding per multiply-add; the tests run both on the same inputs. The
//! tail tiles of a partly filled last panel ([`tail`], [`tail_by_rows`])
//! have no portable twin: they give the bits of [`tile4`] on the same
//! panel, which their test checks.
//!
//! Every function here is `unsafe` only because it must not be called on a
//! CPU without AVX2 and FMA; every load and store reads or writes inside a
//! slice or fixed-size array whose length it has checked (the prefetch
//! address may lie past the weights: a prefetch reads nothing).

use core::arch::x86_64::{
    __m128, __m256, _MM_HINT_T0, _mm_fmadd_ps, _mm_loadu_ps, _mm_prefetch, _mm_set1_ps,
    _mm_storeu_ps, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_set1_ps, _mm256_setzero_ps,
    _mm256_storeu_ps,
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

/// Rows of `A` in one [`tail`] tile.
pub(super) const TAIL_ROWS: usize = 8;

/// The last, partly filled panel against up to [`TAIL_ROWS`] rows of `A`,
/// on its first `W` lanes only (`W` = 4 or 8, the narrowest that holds
/// `live` lanes): eight accumulators of `W` lanes, enough multiply-adds in
/// flight to hide their latency, where the 16-lane tile would spend two
/// registers per row on a panel whose last lanes are padding (the Atari
/// model's second and third layers have 81 and 49 positions, one lane past
/// a whole panel). Each lane sums the same products in the same order, with
/// the same fused multiply-adds, as [`tile4`]: the same bits.
///
/// `a` holds 1 to [`TAIL_ROWS`] rows; `out[r][c0..c0 + live]` receives row
/// `r`'s outputs.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn tail<const W: usize>(
    a: &[(&[[u8; 4]], f32)],
    panel: &[[f32; NR]],
    c0: usize,
    live: usize,
    out: &mut [&mut [f32]],
) {
    let Some(&first) = a.first() else { return };
    let k = panel.len();
    if a.iter().any(|(row, _)| row.len() < k) {
        return;
    }
    // Rows past the last real one repeat it; their sums are dropped. Each
    // is cut to the panel's length, so the loops below index within it.
    let rows: [(&[[u8; 4]], f32); TAIL_ROWS] = core::array::from_fn(|r| {
        let (row, b) = a.get(r).copied().unwrap_or(first);
        (row.get(..k).unwrap_or(&[]), b)
    });
    let mut sums = [[0.0f32; 8]; TAIL_ROWS];
    if W == 8 {
        let mut acc = rows.map(|(_, b)| _mm256_set1_ps(b));
        for (i, bv) in panel.iter().enumerate() {
            let v = load(bv, 0);
            for (acc_r, (row, _)) in acc.iter_mut().zip(&rows) {
                let wv = _mm256_set1_ps(f32::from_le_bytes(row[i]));
                *acc_r = _mm256_fmadd_ps(wv, v, *acc_r);
            }
        }
        for (s, v) in sums.iter_mut().zip(acc) {
            // SAFETY: `s` holds exactly 8 floats.
            unsafe { _mm256_storeu_ps(s.as_mut_ptr(), v) };
        }
    } else {
        let mut acc: [__m128; TAIL_ROWS] = rows.map(|(_, b)| _mm_set1_ps(b));
        for (i, bv) in panel.iter().enumerate() {
            // SAFETY: `bv` holds 16 floats; the load reads the first 4.
            let v = unsafe { _mm_loadu_ps(bv.as_ptr()) };
            for (acc_r, (row, _)) in acc.iter_mut().zip(&rows) {
                let wv = _mm_set1_ps(f32::from_le_bytes(row[i]));
                *acc_r = _mm_fmadd_ps(wv, v, *acc_r);
            }
        }
        for (s, v) in sums.iter_mut().zip(acc) {
            // SAFETY: `s` holds 8 floats; the store writes the first 4.
            unsafe { _mm_storeu_ps(s.as_mut_ptr(), v) };
        }
    }
    for (dst, s) in out.iter_mut().zip(&sums).take(a.len()) {
        if let Some(d) = dst.get_mut(c0..) {
            for (o, v) in d.iter_mut().zip(s).take(live.min(W)) {
                *o = *v;
            }
        }
    }
}

/// Columns `0..8` of eight rows: `out[c][r] = rows[r][c]`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn transpose8(r: [__m256; 8]) -> [__m256; 8] {
    use core::arch::x86_64::{
        _mm256_permute2f128_ps, _mm256_shuffle_ps, _mm256_unpackhi_ps, _mm256_unpacklo_ps,
    };
    {
        let t0 = _mm256_unpacklo_ps(r[0], r[1]);
        let t1 = _mm256_unpackhi_ps(r[0], r[1]);
        let t2 = _mm256_unpacklo_ps(r[2], r[3]);
        let t3 = _mm256_unpackhi_ps(r[2], r[3]);
        let t4 = _mm256_unpacklo_ps(r[4], r[5]);
        let t5 = _mm256_unpackhi_ps(r[4], r[5]);
        let t6 = _mm256_unpacklo_ps(r[6], r[7]);
        let t7 = _mm256_unpackhi_ps(r[6], r[7]);
        let u0 = _mm256_shuffle_ps::<0x44>(t0, t2);
        let u1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
        let u2 = _mm256_shuffle_ps::<0x44>(t1, t3);
        let u3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
        let u4 = _mm256_shuffle_ps::<0x44>(t4, t6);
        let u5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
        let u6 = _mm256_shuffle_ps::<0x44>(t5, t7);
        let u7 = _mm256_shuffle_ps::<0xEE>(t5, t7);
        [
            _mm256_permute2f128_ps::<0x20>(u0, u4),
            _mm256_permute2f128_ps::<0x20>(u1, u5),
            _mm256_permute2f128_ps::<0x20>(u2, u6),
            _mm256_permute2f128_ps::<0x20>(u3, u7),
            _mm256_permute2f128_ps::<0x31>(u0, u4),
            _mm256_permute2f128_ps::<0x31>(u1, u5),
            _mm256_permute2f128_ps::<0x31>(u2, u6),
            _mm256_permute2f128_ps::<0x31>(u3, u7),
        ]
    }
}

/// Groups of eight rows in one [`tail_by_rows`] call.
pub(super) const ROW_GROUPS: usize = 8;

/// The last panel's first `live` lanes against `8 g` rows of `A` (`g` up to
/// [`ROW_GROUPS`]), eight rows to a register: for a panel with one or two
/// live lanes, where [`tail`] would still spend four lanes of every
/// multiply-add on padding. Blocks of eight weights of eight rows are
/// transposed in registers into eight columns, each multiplied by one
/// broadcast panel value; every output still sums its products in order
/// of `k` with one fused multiply-add each, as [`tile4`] does: the same
/// bits.
///
/// `a` holds a multiple of eight rows, at most `8 * ROW_GROUPS` (other
/// calls write nothing); `out[r][c0..c0 + live]` receives row `r`'s
/// outputs.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn tail_by_rows(
    a: &[(&[[u8; 4]], f32)],
    panel: &[[f32; NR]],
    c0: usize,
    live: usize,
    out: &mut [&mut [f32]],
) {
    let k = panel.len();
    let groups = a.len() / 8;
    if !a.len().is_multiple_of(8)
        || groups > ROW_GROUPS
        || out.len() < a.len()
        || a.iter().any(|(row, _)| row.len() < k)
    {
        return;
    }
    for j in 0..live.min(NR) {
        let mut acc = [_mm256_setzero_ps(); ROW_GROUPS];
        for (acc_g, rows) in acc.iter_mut().zip(a.chunks_exact(8)) {
            let b: [f32; 8] = core::array::from_fn(|r| rows[r].1);
            // SAFETY: `b` holds exactly 8 floats.
            *acc_g = unsafe { _mm256_loadu_ps(b.as_ptr()) };
        }
        // Eight weights of every row at a time, as blocks the rows share.
        let (blocks, _) = panel.as_chunks::<8>();
        let i = blocks.len() * 8;
        let cut: [[&[[[u8; 4]; 8]]; 8]; ROW_GROUPS] = core::array::from_fn(|g| {
            core::array::from_fn(|r| {
                a.get(g * 8 + r)
                    .map_or(&[][..], |(row, _)| row.as_chunks::<8>().0)
            })
        });
        for (kb, pb) in blocks.iter().enumerate() {
            let ps: [__m256; 8] = core::array::from_fn(|c| _mm256_set1_ps(pb[c][j]));
            for (acc_g, rows) in acc.iter_mut().zip(&cut).take(groups) {
                let w: [__m256; 8] = core::array::from_fn(|r| {
                    rows[r]
                        .get(kb)
                        .map_or(_mm256_setzero_ps(), |w| load_words(w))
                });
                for (col, p) in transpose8(w).into_iter().zip(ps) {
                    *acc_g = _mm256_fmadd_ps(col, p, *acc_g);
                }
            }
        }
        for (ii, bv) in panel.iter().enumerate().skip(i) {
            let p = _mm256_set1_ps(bv[j]);
            for (acc_g, rows) in acc.iter_mut().zip(a.chunks_exact(8)) {
                let w: [f32; 8] = core::array::from_fn(|r| {
                    rows[r].0.get(ii).map_or(0.0, |w| f32::from_le_bytes(*w))
                });
                // SAFETY: `w` holds exactly 8 floats.
                let wv = unsafe { _mm256_loadu_ps(w.as_ptr()) };
                *acc_g = _mm256_fmadd_ps(wv, p, *acc_g);
            }
        }
        for (dsts, acc_g) in out.chunks_mut(8).zip(acc).take(groups) {
            let mut v = [0.0f32; 8];
            // SAFETY: `v` holds exactly 8 floats.
            unsafe { _mm256_storeu_ps(v.as_mut_ptr(), acc_g) };
            for (dst, x) in dsts.iter_mut().zip(v) {
                if let Some(o) = dst.get_mut(c0 + j) {
                    *o = x;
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
#[inline]
#[target_feature(enable = "avx2,fma")]
fn load_words(w: &[[u8; 4]; 8]) -> __m256 {
    let mut v = [0.0f32; 8];
    for (x, b) in v.iter_mut().zip(w) {
        *x = f32::from_le_bytes(*b);
    }
    // SAFETY: `v` holds exactly 8 floats.
    unsafe { _mm256_loadu_ps(v.as_ptr()) }
}

/// Rows ahead of the current one whose weights [`dense_block`] asks the
/// cache for: 32, 8 KiB of a 64-output layer (a shorter distance left the
/// heads waiting on their weights; `docs/results/cb-core-forward.md`).
const PREFETCH: usize = 32;

/// One block of `8 * V` outputs of a dense layer (`V` registers of
/// accumulators): `acc[j] += sum_i x[i] * row_i[c0 + j]` over the rows whose
/// input is non-zero, as [`super::dense`]'s portable loop. `acc` must hold
/// `8 * V` values (other lengths are left as they are). `V = 8` reads each
/// 64-output row of the heads in one pass, where two passes of 32 stream
/// every row twice.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn dense_block<'w, const V: usize>(
    x: &[f32],
    rows: impl Iterator<Item = &'w [[u8; 4]]>,
    c0: usize,
    acc: &mut [f32],
) {
    if acc.len() != 8 * V {
        return;
    }
    let mut regs = [_mm256_setzero_ps(); V];
    for (a, b) in regs.iter_mut().zip(acc.as_chunks::<8>().0) {
        // SAFETY: `b` holds exactly 8 floats.
        *a = unsafe { _mm256_loadu_ps(b.as_ptr()) };
    }
    for (&xi, row) in x.iter().zip(rows) {
        if xi == 0.0 {
            continue;
        }
        let Some(ws) = row.get(c0..c0 + 8 * V) else {
            continue;
        };
        // The same block of the row `PREFETCH` rows ahead (rows are
        // consecutive, `row.len()` apart): the heads' weights do not fit
        // the L2 cache, and the hardware prefetcher alone left the loop
        // waiting on them. A prefetch is a hint: an address past the
        // weights is not read and cannot fault.
        let ahead = ws.as_ptr().wrapping_add(PREFETCH.wrapping_mul(row.len()));
        for line in (0..8 * V).step_by(16) {
            _mm_prefetch::<_MM_HINT_T0>(ahead.wrapping_add(line).cast());
        }
        let xv = _mm256_set1_ps(xi);
        for (a, w) in regs.iter_mut().zip(ws.as_chunks::<8>().0) {
            *a = _mm256_fmadd_ps(xv, load_words(w), *a);
        }
    }
    for (dst, a) in acc.as_chunks_mut::<8>().0.iter_mut().zip(regs) {
        // SAFETY: `dst` holds exactly 8 floats.
        unsafe { _mm256_storeu_ps(dst.as_mut_ptr(), a) };
    }
}
