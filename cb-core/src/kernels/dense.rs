//! Fully connected layer: `y = x W + b` with burn's `[in, out]` weight layout.

use crate::blob::F32Le;
use crate::error::{Error, Result};
use crate::simd::Level;

/// `out[j] = bias[j] + sum_i x[i] * weight[i][j]`, `weight` row-major
/// `[x.len(), out.len()]`.
///
/// Outputs are computed in blocks of [`BLOCK`] held in registers while every
/// input row streams past; zero inputs (frequent after ReLU) are skipped.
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
    let avx2 = crate::simd::avx2(level);
    #[cfg(not(target_arch = "x86_64"))]
    let _ = avx2;
    let neon = crate::simd::neon(level);
    #[cfg(not(target_arch = "aarch64"))]
    let _ = neon;
    let n_out = out.len();
    let needed = x.len().checked_mul(n_out).ok_or(Error::SizeOverflow)?;
    if weight.len() != needed || bias.len() != n_out {
        return Err(Error::KernelLength {
            what: "dense weight or bias",
        });
    }
    if n_out == 0 {
        return Ok(());
    }
    let rows = weight.words().chunks_exact(n_out);
    for (c, (dst, b)) in out
        .chunks_mut(BLOCK)
        .zip(bias.words().chunks(BLOCK))
        .enumerate()
    {
        let c0 = c * BLOCK;
        #[cfg(target_arch = "x86_64")]
        if avx2
            && let (Ok(full), Ok(b)) = (
                <&mut [f32; BLOCK]>::try_from(&mut *dst),
                <&[[u8; 4]; BLOCK]>::try_from(b),
            )
        {
            // SAFETY: `avx2` holds only where the CPU has AVX2 and FMA.
            *full = unsafe { super::x86::dense_block32(x, rows.clone(), c0, b) };
            continue;
        }
        #[cfg(target_arch = "aarch64")]
        if neon
            && let (Ok(full), Ok(b)) = (
                <&mut [f32; BLOCK]>::try_from(&mut *dst),
                <&[[u8; 4]; BLOCK]>::try_from(b),
            )
        {
            *full = super::neon::dense_block32(x, rows.clone(), c0, b);
            continue;
        }
        let mut acc = [0.0f32; BLOCK];
        for (a, b) in acc.iter_mut().zip(b) {
            *a = f32::from_le_bytes(*b);
        }
        if dst.len() == BLOCK {
            // A whole block: fixed-size rows, so the accumulators stay in
            // registers across the inputs.
            for (&xi, row) in x.iter().zip(rows.clone()) {
                if xi == 0.0 {
                    continue;
                }
                let Some(ws) = row.get(c0..).and_then(|r| r.first_chunk::<BLOCK>()) else {
                    continue;
                };
                for (a, w) in acc.iter_mut().zip(ws) {
                    *a += xi * f32::from_le_bytes(*w);
                }
            }
        } else {
            for (&xi, row) in x.iter().zip(rows.clone()) {
                if xi == 0.0 {
                    continue;
                }
                let Some(ws) = row.get(c0..) else { continue };
                for (a, w) in acc.iter_mut().zip(ws) {
                    *a += xi * f32::from_le_bytes(*w);
                }
            }
        }
        for (o, a) in dst.iter_mut().zip(&acc) {
            *o = *a;
        }
    }
    Ok(())
}

/// Outputs accumulated together in registers: 32 (four AVX2 registers),
/// and 8 on 32-bit ARM, whose 32 single-precision registers cannot hold 32
/// accumulators and their operands (QEMU counts on the Cortex-M4 firmware,
/// policy network: 8 per block 4.39 instructions per MAC, 4 4.73, 16 4.69,
/// 32 5.08). Each output sums in the same order either way.
pub const BLOCK: usize = if cfg!(target_arch = "arm") { 8 } else { 32 };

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
        for level in crate::simd::supported() {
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
