//! Fully connected layer: `y = x W + b` with burn's `[in, out]` weight layout.

use crate::blob::F32Le;
use crate::error::{Error, Result};
use crate::simd::Level;

/// `out[j] = bias[j] + sum_i x[i] * weight[i][j]`, `weight` row-major
/// `[x.len(), out.len()]`.
///
/// Outputs are computed in blocks of [`BLOCK`] (64 at AVX2) held in
/// registers while every input row streams past; zero inputs (frequent
/// after ReLU) are skipped.
pub fn forward(x: &[f32], weight: F32Le<'_>, bias: F32Le<'_>, out: &mut [f32]) -> Result<()> {
    forward_at(crate::simd::active(), x, weight, bias, out)
}

/// [`forward`] with the loops of `level` (a level this machine does not
/// support runs the portable loop).
pub fn forward_at(
    level: Level,
    x: &[f32],
    weight: F32Le<'_>,
    bias: F32Le<'_>,
    out: &mut [f32],
) -> Result<()> {
    forward_batch_at(level, x, 1, weight, bias, out)
}

/// Input rows per pass of [`forward_batch`] over its samples: with
/// [`BLOCK`] = 32 outputs, 16 KiB of weights, which stay in the L1 cache
/// while every sample's accumulators run over them.
pub const BATCH_ROWS: usize = 128;

/// [`forward`] for `n` samples at once: `xs` is `n` inputs of `xs.len() /
/// n` values each, `out` `n` rows of `out.len() / n` outputs. Each block of
/// weights ([`BLOCK`] outputs by [`BATCH_ROWS`] inputs, or 64 by 64 at
/// AVX2: the same 16 KiB) is read from memory
/// once for all the samples instead of once per sample, and every output
/// sums the same products in the same order as [`forward`] on its sample, so
/// the results are the same bits.
pub fn forward_batch(
    xs: &[f32],
    n: usize,
    weight: F32Le<'_>,
    bias: F32Le<'_>,
    out: &mut [f32],
) -> Result<()> {
    forward_batch_at(crate::simd::active(), xs, n, weight, bias, out)
}

/// [`forward_batch`] with the loops of `level`.
pub fn forward_batch_at(
    level: Level,
    xs: &[f32],
    n: usize,
    weight: F32Le<'_>,
    bias: F32Le<'_>,
    out: &mut [f32],
) -> Result<()> {
    const LENGTHS: Error = Error::KernelLength {
        what: "dense weight or bias",
    };
    if n == 0 {
        return if xs.is_empty() && out.is_empty() {
            Ok(())
        } else {
            Err(LENGTHS)
        };
    }
    let (n_in, n_out) = (xs.len() / n, out.len() / n);
    let needed = n_in.checked_mul(n_out).ok_or(Error::SizeOverflow)?;
    if !xs.len().is_multiple_of(n)
        || !out.len().is_multiple_of(n)
        || weight.len() != needed
        || bias.len() != n_out
    {
        return Err(LENGTHS);
    }
    if n_out == 0 {
        return Ok(());
    }
    let rows = weight.words().chunks_exact(n_out);
    let width = block_width(level);
    // Rows per pass over the samples: the same bytes of weights (16 KiB)
    // at either block width.
    let chunk = if n == 1 {
        n_in.max(1)
    } else {
        BATCH_ROWS * BLOCK / width
    };
    for (c, b) in bias.words().chunks(width).enumerate() {
        let c0 = c * width;
        for dst in out.chunks_exact_mut(n_out) {
            let dst = dst.get_mut(c0..c0 + b.len()).ok_or(LENGTHS)?;
            for (o, b) in dst.iter_mut().zip(b) {
                *o = f32::from_le_bytes(*b);
            }
        }
        let mut r0 = 0;
        while r0 < n_in {
            let r1 = (r0 + chunk).min(n_in);
            for (x, dst) in xs.chunks_exact(n_in).zip(out.chunks_exact_mut(n_out)) {
                let x = x.get(r0..r1).ok_or(LENGTHS)?;
                let part = rows.clone().skip(r0);
                let dst = dst.get_mut(c0..c0 + b.len()).ok_or(LENGTHS)?;
                #[cfg(target_arch = "x86_64")]
                if dst.len() == WIDE && crate::simd::avx2(level) {
                    // SAFETY: `avx2` holds only where the CPU has AVX2 and FMA.
                    unsafe { super::x86::dense_block::<{ WIDE / 8 }>(x, part, c0, dst) };
                    continue;
                }
                if width != BLOCK {
                    // A last block narrower than `WIDE`: `BLOCK`s of it.
                    for (s, sub) in dst.chunks_mut(BLOCK).enumerate() {
                        let (c0, part) = (c0 + s * BLOCK, part.clone());
                        if let Ok(full) = <&mut [f32; BLOCK]>::try_from(&mut *sub) {
                            block(level, x, part, c0, full);
                        } else {
                            partial(x, part, c0, sub);
                        }
                    }
                } else if let Ok(full) = <&mut [f32; BLOCK]>::try_from(&mut *dst) {
                    // The loop above with its one chunk, written out: through
                    // the loop the Cortex-M4's f32 pass took 1% more
                    // instructions.
                    block(level, x, part, c0, full);
                } else {
                    partial(x, part, c0, dst);
                }
            }
            r0 = r1;
        }
    }
    Ok(())
}

/// `acc[j] += sum_i x[i] * row_i[c0 + j]` over the rows `rows` (one per
/// input, in order, zero inputs skipped) for a whole block, with the loop of
/// `level`.
fn block<'w>(
    level: Level,
    x: &[f32],
    rows: impl Iterator<Item = &'w [[u8; 4]]> + Clone,
    c0: usize,
    acc: &mut [f32; BLOCK],
) {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2(level) {
        // SAFETY: `avx2` holds only where the CPU has AVX2 and FMA.
        unsafe { super::x86::dense_block::<{ BLOCK / 8 }>(x, rows, c0, acc) };
        return;
    }
    #[cfg(target_arch = "aarch64")]
    if crate::simd::neon(level) {
        *acc = super::neon::dense_block32(x, rows, c0, acc);
        return;
    }
    let _ = level;
    // A local copy and fixed-size rows, so the accumulators stay in
    // registers across the inputs (through the reference, the Cortex-M4
    // build loaded and stored them around every multiply-add).
    let mut a = *acc;
    for (&xi, row) in x.iter().zip(rows) {
        if xi == 0.0 {
            continue;
        }
        let Some(ws) = row.get(c0..).and_then(|r| r.first_chunk::<BLOCK>()) else {
            continue;
        };
        for (a, w) in a.iter_mut().zip(ws) {
            *a += xi * f32::from_le_bytes(*w);
        }
    }
    *acc = a;
}

/// [`block`] for the last, shorter block (portable at every level).
fn partial<'w>(x: &[f32], rows: impl Iterator<Item = &'w [[u8; 4]]>, c0: usize, acc: &mut [f32]) {
    for (&xi, row) in x.iter().zip(rows) {
        if xi == 0.0 {
            continue;
        }
        let Some(ws) = row.get(c0..) else { continue };
        for (a, w) in acc.iter_mut().zip(ws) {
            *a += xi * f32::from_le_bytes(*w);
        }
    }
}

/// Outputs accumulated together in registers: 32 (four AVX2 registers),
/// and 8 on 32-bit ARM, whose 32 single-precision registers cannot hold 32
/// accumulators and their operands (QEMU counts on the Cortex-M4 firmware,
/// policy network: 8 per block 4.39 instructions per MAC, 4 4.73, 16 4.69,
/// 32 5.08). Each output sums in the same order either way.
pub const BLOCK: usize = if cfg!(target_arch = "arm") { 8 } else { 32 };

/// Outputs per block at [`Level::Avx2Fma`] and above: 64 (eight of the
/// sixteen AVX2 registers), so that a 64-output layer such as the mu and
/// sigma heads streams each weight row once, in one contiguous 256-byte
/// read, instead of two 128-byte halves in two passes over the whole
/// matrix. A narrower last block falls back to [`BLOCK`]s.
const WIDE: usize = 64;

/// Outputs per block at `level`.
fn block_width(level: Level) -> usize {
    if cfg!(target_arch = "x86_64") && crate::simd::avx2(level) {
        WIDE
    } else {
        BLOCK
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_level_matches_the_direct_sum_with_partial_blocks_and_zeros() {
        let (n_in, n_out) = (37, 70);
        let x: [f32; 37] = core::array::from_fn(|i| {
            if i % 5 == 0 {
                0.0
            } else {
                (i as f32 * 0.7).sin()
            }
        });
        let w: [f32; 37 * 70] = core::array::from_fn(|i| (i as f32 * 0.013).cos());
        let b: [f32; 70] = core::array::from_fn(|i| i as f32 * 0.1 - 3.0);
        let mut wb = [0u8; 4 * 37 * 70];
        for (c, v) in wb.chunks_exact_mut(4).zip(&w) {
            c.copy_from_slice(&v.to_le_bytes());
        }
        let mut bb = [0u8; 4 * 70];
        for (c, v) in bb.chunks_exact_mut(4).zip(&b) {
            c.copy_from_slice(&v.to_le_bytes());
        }
        let mut levels = 0;
        // Every level, supported here or not (an unsupported one runs the
        // portable loop).
        use crate::simd::Level;
        for level in [Level::Portable, Level::Avx2Fma, Level::Neon] {
            let mut out = [0.0f32; 70];
            forward_at(level, &x, F32Le::new(&wb), F32Le::new(&bb), &mut out).unwrap();
            for j in 0..n_out {
                let want = b[j] + (0..n_in).map(|i| x[i] * w[i * n_out + j]).sum::<f32>();
                assert!(
                    (out[j] - want).abs() < 1e-5,
                    "{level:?} [{j}] {} vs {want}",
                    out[j]
                );
            }
            levels += 1;
        }
        assert!(levels >= 1);
    }

    #[test]
    fn a_batch_is_each_sample_alone_bit_for_bit_at_every_level() {
        // 300 inputs: two full row chunks and a partial one (four and a
        // partial one of 64 rows at AVX2); 70 outputs: two
        // whole blocks and a partial one (BLOCK 32; 8 on ARM).
        extern crate std;
        use std::vec::Vec;
        let (n_in, n_out, n) = (300, 70, 5);
        let xs: Vec<f32> = (0..n * n_in)
            .map(|i| {
                if i % 7 == 0 {
                    0.0
                } else {
                    (i as f32 * 0.37).sin()
                }
            })
            .collect();
        let w: Vec<u8> = (0..n_in * n_out)
            .flat_map(|i| (i as f32 * 0.011).cos().to_le_bytes())
            .collect();
        let b: Vec<u8> = (0..n_out)
            .flat_map(|i| (i as f32 * 0.1 - 3.0).to_le_bytes())
            .collect();
        for level in crate::simd::supported() {
            let mut batch = std::vec![0.0f32; n * n_out];
            forward_batch_at(level, &xs, n, F32Le::new(&w), F32Le::new(&b), &mut batch).unwrap();
            for (x, got) in xs.chunks_exact(n_in).zip(batch.chunks_exact(n_out)) {
                let mut one = [0.0f32; 70];
                forward_at(level, x, F32Le::new(&w), F32Le::new(&b), &mut one).unwrap();
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(got), bits(&one), "{level:?}");
            }
        }
        let mut out = [0.0f32; 4];
        assert_eq!(
            forward_batch(&xs[..7], 2, F32Le::new(&w), F32Le::new(&b), &mut out),
            Err(Error::KernelLength {
                what: "dense weight or bias"
            })
        );
    }

    /// The 64-output blocks of the AVX2 level give each output the bits of
    /// the 32-output blocks (the same products in the same order): a layer
    /// of 64 or 128 outputs against the same layer cut into 32-output
    /// layers, at every level.
    #[test]
    fn wide_blocks_give_the_bits_of_narrow_ones() {
        extern crate std;
        use std::vec::Vec;
        let n_in = 300;
        let x: Vec<f32> = (0..n_in)
            .map(|i| {
                if i % 9 == 0 {
                    0.0
                } else {
                    (i as f32 * 0.41).sin()
                }
            })
            .collect();
        for n_out in [64usize, 96, 128] {
            let w: Vec<f32> = (0..n_in * n_out)
                .map(|i| (i as f32 * 0.017).cos())
                .collect();
            let b: Vec<f32> = (0..n_out).map(|i| i as f32 * 0.05 - 1.0).collect();
            let bytes = |v: &[f32]| -> Vec<u8> { v.iter().flat_map(|x| x.to_le_bytes()).collect() };
            for level in crate::simd::supported() {
                let mut whole = std::vec![0.0f32; n_out];
                forward_at(
                    level,
                    &x,
                    F32Le::new(&bytes(&w)),
                    F32Le::new(&bytes(&b)),
                    &mut whole,
                )
                .unwrap();
                for c0 in (0..n_out).step_by(32) {
                    let part: Vec<f32> = (0..n_in)
                        .flat_map(|i| w[i * n_out + c0..i * n_out + c0 + 32].iter().copied())
                        .collect();
                    let mut got = [0.0f32; 32];
                    let (pw, pb) = (bytes(&part), bytes(&b[c0..c0 + 32]));
                    forward_at(level, &x, F32Le::new(&pw), F32Le::new(&pb), &mut got).unwrap();
                    for (j, (a, g)) in whole[c0..c0 + 32].iter().zip(&got).enumerate() {
                        assert_eq!(a.to_bits(), g.to_bits(), "{level:?} {n_out} [{}]", c0 + j);
                    }
                }
            }
        }
    }

    fn le(v: &[f32]) -> [u8; 24] {
        let mut b = [0u8; 24];
        for (c, x) in b.chunks_exact_mut(4).zip(v) {
            c.copy_from_slice(&x.to_le_bytes());
        }
        b
    }

    #[test]
    fn two_by_three_by_hand() {
        // W = [[1, 2, 3], [4, 5, 6]] ([in=2, out=3]), b = [0.5, -1, 0], x = [1, -2]
        // y = [1 - 8 + 0.5, 2 - 10 - 1, 3 - 12 + 0] = [-6.5, -9, -9]
        let w = le(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let b = le(&[0.5, -1.0, 0.0, 0.0, 0.0, 0.0]);
        let mut out = [0.0; 3];
        forward(&[1.0, -2.0], F32Le::new(&w), F32Le::new(&b[..12]), &mut out).unwrap();
        assert_eq!(out, [-6.5, -9.0, -9.0]);
    }

    #[test]
    fn wrong_weight_size_is_an_error_not_a_panic() {
        let w = le(&[1.0; 6]);
        let mut out = [0.0; 4];
        assert_eq!(
            forward(&[1.0, 2.0], F32Le::new(&w), F32Le::new(&w[..16]), &mut out),
            Err(Error::KernelLength {
                what: "dense weight or bias"
            })
        );
    }
}
