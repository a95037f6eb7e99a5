//! The matrix product behind convolutions: weights times packed patches.
//!
//! `B` (patches) is packed in panels of [`NR`] columns: panel `q` holds columns
//! `q * NR .. q * NR + NR` as `k` consecutive `[f32; NR]` rows, zero past the
//! last column. Four output rows share each panel row while it sits in registers
//! (a 4 x NR register tile), which is what makes the product fast; the
//! accumulators are fixed-size arrays the compiler vectorises. At AVX2, a
//! last panel with at most 8 live columns goes to a narrower tail tile
//! instead (`x86::tail`, or `x86::tail_by_rows` for one or two columns),
//! with the same bits.

use crate::blob::F32Le;
use crate::error::{Error, Result};
use crate::simd::Level;

use super::panel::MR;
pub use super::panel::NR;

/// A weight or output row the checked lengths promise is missing.
const GEMM_ROWS: Error = Error::KernelLength { what: "gemm rows" };

/// Number of packed panel rows (`[f32; NR]`) needed for a `k x n` matrix.
pub fn packed_rows(k: usize, n: usize) -> Option<usize> {
    n.div_ceil(NR).checked_mul(k)
}

/// `out[r][c] = bias[r] + sum_i a[r][i] * b[i][c]` for `r < m`, `c < n`.
///
/// `a` is `m x k` row-major (little-endian words from the blob), `packed` is `B`
/// in panels (see the module docs), `out` is `m x n` row-major.
pub fn gemm_bias(
    a: F32Le<'_>,
    bias: F32Le<'_>,
    m: usize,
    k: usize,
    packed: &[[f32; NR]],
    n: usize,
    out: &mut [f32],
) -> Result<()> {
    gemm_bias_at(crate::simd::active(), a, bias, m, k, packed, n, out)
}

/// [`gemm_bias`] with the register tiles of `level` (a level this machine
/// does not support runs the portable tiles).
#[allow(clippy::too_many_arguments)]
pub fn gemm_bias_at(
    level: Level,
    a: F32Le<'_>,
    bias: F32Le<'_>,
    m: usize,
    k: usize,
    packed: &[[f32; NR]],
    n: usize,
    out: &mut [f32],
) -> Result<()> {
    let avx2 = crate::simd::avx2(level);
    let neon = crate::simd::neon(level);
    let a_len = m.checked_mul(k).ok_or(Error::SizeOverflow)?;
    let out_len = m.checked_mul(n).ok_or(Error::SizeOverflow)?;
    let b_rows = packed_rows(k, n).ok_or(Error::SizeOverflow)?;
    if a.len() != a_len || bias.len() != m {
        return Err(Error::KernelLength {
            what: "gemm weight or bias",
        });
    }
    if packed.len() < b_rows {
        return Err(Error::ScratchTooSmall {
            needed: b_rows,
            found: packed.len(),
        });
    }
    if out.len() < out_len {
        return Err(Error::KernelLength {
            what: "gemm output",
        });
    }
    if n == 0 || k == 0 {
        for (row, b) in out.chunks_exact_mut(n.max(1)).zip(bias.iter()) {
            row.iter_mut().for_each(|o| *o = b);
        }
        return Ok(());
    }
    // At AVX2, a last panel with at most 8 live lanes is left out of the
    // 16-lane tiles and run afterwards by the narrower tail tile.
    let live = n % NR;
    let tail_lanes = match live {
        1..=4 => 4,
        5..=8 => 8,
        _ => 0,
    };
    let split = cfg!(target_arch = "x86_64") && avx2 && tail_lanes != 0;
    let whole = if split { n / NR } else { n.div_ceil(NR) };
    let (packed, tail_panel) = packed.split_at_checked(whole * k).ok_or(GEMM_ROWS)?;
    let rows = a.words().chunks_exact(k);
    let mut r = 0;
    let mut out_rows = out.chunks_exact_mut(n);
    let mut rows = rows.zip(bias.iter()).peekable();
    while rows.peek().is_some() {
        let remaining = m - r;
        if remaining >= MR {
            let mut block: [(&[[u8; 4]], f32); MR] = [(&[], 0.0); MR];
            for slot in block.iter_mut() {
                *slot = rows.next().ok_or(GEMM_ROWS)?;
            }
            let mut outs: [&mut [f32]; MR] = Default::default();
            for o in outs.iter_mut() {
                *o = out_rows.next().ok_or(GEMM_ROWS)?;
            }
            if avx2 {
                // SAFETY: `avx2` holds only where the CPU has AVX2 and FMA.
                #[cfg(target_arch = "x86_64")]
                unsafe {
                    super::x86::tile4(block, packed, k, n, outs)
                }
            } else if neon {
                #[cfg(target_arch = "aarch64")]
                super::neon::tile4(block, packed, k, n, outs);
            } else {
                tile4(block, packed, k, n, outs);
            }
            r += MR;
        } else {
            let (row, b) = rows.next().ok_or(GEMM_ROWS)?;
            let o = out_rows.next().ok_or(GEMM_ROWS)?;
            if avx2 {
                // SAFETY: as above.
                #[cfg(target_arch = "x86_64")]
                unsafe {
                    super::x86::tile1(row, b, packed, k, o)
                }
            } else if neon {
                #[cfg(target_arch = "aarch64")]
                super::neon::tile1(row, b, packed, k, o);
            } else {
                tile1(row, b, packed, k, o);
            }
            r += 1;
        }
    }
    #[cfg(target_arch = "x86_64")]
    if split {
        use super::x86::{ROW_GROUPS, TAIL_ROWS, tail, tail_by_rows};
        let panel = tail_panel.get(..k).ok_or(GEMM_ROWS)?;
        let c0 = whole * NR;
        let mut rows = a.words().chunks_exact(k).zip(bias.iter());
        let mut out_rows = out.chunks_exact_mut(n);
        // One or two live lanes: eight rows to a register, for every whole
        // group of eight rows; the rows left over go to `tail`.
        if live <= 2 {
            let mut left = m - m % 8;
            while left > 0 {
                let take = left.min(8 * ROW_GROUPS);
                let mut block: [(&[[u8; 4]], f32); 8 * ROW_GROUPS] = [(&[], 0.0); 8 * ROW_GROUPS];
                let mut outs: [&mut [f32]; 8 * ROW_GROUPS] = core::array::from_fn(|_| &mut [][..]);
                for (slot, o) in block.iter_mut().zip(outs.iter_mut()).take(take) {
                    let (Some(row), Some(dst)) = (rows.next(), out_rows.next()) else {
                        return Err(GEMM_ROWS);
                    };
                    (*slot, *o) = (row, dst);
                }
                // SAFETY: `split` holds only where the CPU has AVX2 and FMA.
                unsafe { tail_by_rows(&block[..take], panel, c0, live, &mut outs[..take]) };
                left -= take;
            }
        }
        loop {
            let mut block: [(&[[u8; 4]], f32); TAIL_ROWS] = [(&[], 0.0); TAIL_ROWS];
            let mut outs: [&mut [f32]; TAIL_ROWS] = Default::default();
            let mut got = 0;
            for (slot, o) in block.iter_mut().zip(outs.iter_mut()) {
                let (Some(row), Some(dst)) = (rows.next(), out_rows.next()) else {
                    break;
                };
                (*slot, *o) = (row, dst);
                got += 1;
            }
            if got == 0 {
                break;
            }
            let (block, outs) = (&block[..got], &mut outs[..got]);
            // SAFETY: `split` holds only where the CPU has AVX2 and FMA.
            unsafe {
                if tail_lanes == 4 {
                    tail::<4>(block, panel, c0, live, outs);
                } else {
                    tail::<8>(block, panel, c0, live, outs);
                }
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (split, tail_panel, tail_lanes);
    Ok(())
}

/// Four rows of `A` against every panel. Always inlined: the compiler's
/// choice depends on the size of `gemm_bias_at` (a larger dispatcher once
/// left it out of line, and the portable Atari pass took 1.9x as long on
/// x86-64).
#[inline(always)]
fn tile4(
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
        let mut acc = [[b0; NR], [b1; NR], [b2; NR], [b3; NR]];
        for ((((bv, w0), w1), w2), w3) in panel.iter().zip(a0).zip(a1).zip(a2).zip(a3) {
            let w = [
                f32::from_le_bytes(*w0),
                f32::from_le_bytes(*w1),
                f32::from_le_bytes(*w2),
                f32::from_le_bytes(*w3),
            ];
            for (acc_row, wi) in acc.iter_mut().zip(w) {
                for (x, b) in acc_row.iter_mut().zip(bv) {
                    *x += wi * *b;
                }
            }
        }
        for (dst, acc_row) in out.iter_mut().zip(&acc) {
            if let Some(d) = dst.get_mut(c0..) {
                for (o, v) in d.iter_mut().zip(acc_row) {
                    *o = *v;
                }
            }
        }
    }
}

/// One row of `A` against every panel (the rows left over after tiles of four).
fn tile1(a: &[[u8; 4]], bias: f32, packed: &[[f32; NR]], k: usize, out: &mut [f32]) {
    for (panel, dst) in packed.chunks_exact(k).zip(out.chunks_mut(NR)) {
        let mut acc = [bias; NR];
        for (bv, w) in panel.iter().zip(a) {
            let w = f32::from_le_bytes(*w);
            for (x, b) in acc.iter_mut().zip(bv) {
                *x += w * *b;
            }
        }
        for (o, v) in dst.iter_mut().zip(&acc) {
            *o = *v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn le(v: &[f32], buf: &mut [u8]) {
        for (c, x) in buf.chunks_exact_mut(4).zip(v) {
            c.copy_from_slice(&x.to_le_bytes());
        }
    }

    /// Pack a row-major `k x n` matrix into panels.
    #[allow(clippy::needless_range_loop)]
    fn pack(b: &[f32], k: usize, n: usize, out: &mut [[f32; NR]]) {
        for q in 0..n.div_ceil(NR) {
            for i in 0..k {
                for j in 0..NR {
                    let c = q * NR + j;
                    out[q * k + i][j] = if c < n { b[i * n + c] } else { 0.0 };
                }
            }
        }
    }

    #[test]
    fn matches_the_naive_product_for_awkward_sizes() {
        // Sizes that exercise the 4-row tile, the leftover rows and a partial panel.
        for &(m, k, n) in &[(1, 1, 1), (4, 3, 16), (5, 7, 17), (6, 2, 33), (9, 5, 3)] {
            let a: [f32; 64] = core::array::from_fn(|i| (i as f32 * 0.37).sin());
            let b: [f32; 256] = core::array::from_fn(|i| (i as f32 * 0.11).cos());
            let bias: [f32; 16] = core::array::from_fn(|i| i as f32 * 0.5 - 2.0);
            let mut a_bytes = [0u8; 256];
            le(&a[..m * k], &mut a_bytes);
            let mut bias_bytes = [0u8; 64];
            le(&bias[..m], &mut bias_bytes);
            let mut packed = [[0.0f32; NR]; 64];
            pack(&b[..k * n], k, n, &mut packed);
            // Every level, supported here or not: one this machine lacks
            // must run the portable tiles, not nothing.
            use crate::simd::Level;
            for level in [Level::Portable, Level::Avx2Fma, Level::Neon] {
                let mut out = [0.0f32; 512];
                gemm_bias_at(
                    level,
                    F32Le::new(&a_bytes[..4 * m * k]),
                    F32Le::new(&bias_bytes[..4 * m]),
                    m,
                    k,
                    &packed,
                    n,
                    &mut out,
                )
                .unwrap();
                for r in 0..m {
                    for c in 0..n {
                        let want: f32 =
                            bias[r] + (0..k).map(|i| a[r * k + i] * b[i * n + c]).sum::<f32>();
                        let got = out[r * n + c];
                        assert!(
                            (got - want).abs() < 1e-5,
                            "{level:?} ({m},{k},{n}) [{r}][{c}]: {got} vs {want}"
                        );
                    }
                }
            }
        }
    }

    /// The narrow tile of a partly filled last panel gives the bits of
    /// the 16-lane tiles: the same product with the columns padded to a
    /// whole panel (which takes no tail tile) must agree bit for bit on the
    /// real columns, for every count of live lanes and of rows.
    #[test]
    fn the_tail_tile_gives_the_bits_of_the_whole_panel_tiles() {
        extern crate std;
        use std::vec;
        let mut checked = 0;
        // m past 64 takes several `tail_by_rows` blocks; n = 18 and 34
        // leave two live lanes past whole panels.
        for m in [1usize, 3, 4, 7, 8, 9, 13, 16, 17, 72, 129] {
            for n in [
                1usize, 2, 3, 4, 5, 7, 8, 9, 16, 17, 18, 20, 24, 31, 33, 34, 49, 81,
            ] {
                let k = 1 + (m * 7 + n * 3) % 37;
                let a: vec::Vec<u8> = (0..m * k)
                    .flat_map(|i| ((i as f32 * 0.37).sin() * 3.0).to_le_bytes())
                    .collect();
                let bias: vec::Vec<u8> = (0..m)
                    .flat_map(|i| (i as f32 * 0.25 - 1.0).to_le_bytes())
                    .collect();
                let padded = n.div_ceil(NR) * NR;
                let b: vec::Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
                let mut packed = vec![[0.0f32; NR]; n.div_ceil(NR) * k];
                pack(&b, k, n, &mut packed);
                for level in crate::simd::supported() {
                    let mut got = vec![0.0f32; m * n];
                    let mut want = vec![0.0f32; m * padded];
                    let (a, bias) = (F32Le::new(&a), F32Le::new(&bias));
                    gemm_bias_at(level, a, bias, m, k, &packed, n, &mut got).unwrap();
                    gemm_bias_at(level, a, bias, m, k, &packed, padded, &mut want).unwrap();
                    for r in 0..m {
                        for c in 0..n {
                            assert_eq!(
                                got[r * n + c].to_bits(),
                                want[r * padded + c].to_bits(),
                                "{level:?} m {m} n {n} k {k} [{r}][{c}]"
                            );
                        }
                    }
                    checked += 1;
                }
            }
        }
        assert!(checked >= 11 * 18);
    }

    #[test]
    fn a_wrong_weight_is_a_kernel_length_error_and_short_panels_short_scratch() {
        let a = [0u8; 4 * 6];
        let bias = [0u8; 4 * 2];
        let packed = [[0.0f32; NR]; 3];
        let mut out = [0.0f32; 2];
        let run = |a: &[u8], packed: &[[f32; NR]], out: &mut [f32]| {
            gemm_bias(F32Le::new(a), F32Le::new(&bias), 2, 3, packed, 1, out)
        };
        assert_eq!(run(&a, &packed, &mut out), Ok(()));
        assert_eq!(
            run(&a[..20], &packed, &mut out),
            Err(Error::KernelLength {
                what: "gemm weight or bias"
            })
        );
        assert_eq!(
            run(&a, &packed[..2], &mut out),
            Err(Error::ScratchTooSmall {
                needed: 3,
                found: 2
            })
        );
        assert_eq!(
            run(&a, &packed, &mut out[..1]),
            Err(Error::KernelLength {
                what: "gemm output"
            })
        );
    }
}
