//! int8 fully connected layer (and head) with burn's `[in, out]` weight
//! layout.
//!
//! [`dense`] is the scalar kernel (the oracle); [`dense_at`] runs the AVX2
//! loop of [`super::x86`] or the VNNI one of [`super::x86_vnni`]
//! where the level asks for it and the CPU has it, and with the `dsp`
//! feature on ARM the SMLAD loop of [`super::arm`] (the firmware's), with
//! the same int32 accumulators.

use super::activation::Fused;
use super::requant::requant;
use crate::error::{Error, Result};
use crate::quant::linear::QLinear;
use crate::simd::Level;

/// Outputs accumulated together (one row slice of the weight per input).
const BLOCK: usize = 16;

/// `out[j] = requant(bias[j] + sum_i w[i][j] * (input[i] - in_zp))` for
/// `j < outputs`, [`BLOCK`] outputs at a time with wrapping int32
/// accumulators, as TFLM.
pub(crate) fn dense(lin: &QLinear<'_>, input: &[i8], outputs: usize, out: &mut [i8]) -> Result<()> {
    dense_from(0, lin, input, outputs, out, Fused::Floor(i8::MIN))
}

/// [`dense`] for outputs `first..outputs` only (the SIMD kernels' leftover
/// outputs), each through the fused activation `act` (see [`dense_at`]).
fn dense_from(
    first: usize,
    lin: &QLinear<'_>,
    input: &[i8],
    outputs: usize,
    out: &mut [i8],
    act: Fused<'_>,
) -> Result<()> {
    let mut o0 = first;
    while o0 < outputs {
        let n = BLOCK.min(outputs - o0);
        let mut acc = [0i32; BLOCK];
        for (j, a) in acc.iter_mut().take(n).enumerate() {
            *a = lin.bias.get(o0 + j).ok_or(Error::KernelLength {
                what: "int8 dense bias",
            })?;
        }
        for (i, &x) in input.iter().enumerate() {
            let xv = i32::from(x) - lin.in_zp;
            let start = i * outputs + o0;
            let row = lin
                .weight
                .get(start..start + n)
                .ok_or(Error::KernelLength {
                    what: "int8 dense weight",
                })?;
            for (a, &w) in acc.iter_mut().zip(row) {
                *a = a.wrapping_add(xv * i32::from(w as i8));
            }
        }
        for (j, &a) in acc.iter().take(n).enumerate() {
            *out.get_mut(o0 + j).ok_or(Error::KernelLength {
                what: "int8 dense output",
            })? = act.one(requant(a, lin, o0 + j)?);
        }
        o0 += n;
    }
    Ok(())
}

/// [`dense`] with the multiply-accumulate loop of `level` (a level this
/// machine does not support runs the scalar kernel), then the activation
/// `act` on every output: a ReLU or a leaky ReLU that follows the layer,
/// fused (`Fused::Floor(i8::MIN)` for none). Bit for bit [`dense`]'s
/// outputs, then the activation's.
pub(crate) fn dense_at(
    level: Level,
    lin: &QLinear<'_>,
    input: &[i8],
    outputs: usize,
    out: &mut [i8],
    act: Fused<'_>,
) -> Result<()> {
    // The DSP path applies the activation as it writes its outputs.
    #[cfg(all(target_arch = "arm", feature = "dsp"))]
    if (-128..=127).contains(&lin.in_zp) {
        return dense_dsp(lin, input, outputs, out, act);
    }
    unfused(level, lin, input, outputs, out)?;
    let out = out.get_mut(..outputs).ok_or(Error::KernelLength {
        what: "int8 dense output",
    })?;
    act.apply(out);
    Ok(())
}

/// [`dense_at`]'s layer, without the activation.
fn unfused(
    level: Level,
    lin: &QLinear<'_>,
    input: &[i8],
    outputs: usize,
    out: &mut [i8],
) -> Result<()> {
    #[cfg(target_arch = "x86_64")]
    if let Some(enc) = crate::simd::vnni(level) {
        return dense_vnni(enc, lin, input, outputs, out);
    }
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2(level) && (-128..=127).contains(&lin.in_zp) {
        return dense_avx2(lin, input, outputs, out);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = level;
    dense(lin, input, outputs, out)
}

/// Input pairs the DSP path packs on the stack (2 KiB); a longer input runs
/// the scalar kernel.
#[cfg(all(target_arch = "arm", feature = "dsp"))]
const DSP_PAIRS: usize = 512;

/// The smaller packing buffer of the DSP path (256 bytes, enough for a
/// head on 64 features).
#[cfg(all(target_arch = "arm", feature = "dsp"))]
const FEW_PAIRS: usize = 64;

/// [`dense`] with SMLAD sums of four outputs over two inputs at a time
/// ([`super::arm::dense_quad`]), for an ARMv7E-M core (the `dsp` feature)
/// and an int8 input zero point (so `x - zp` fits an int16 half). The inputs
/// minus the zero point are packed in pairs once per call; an odd last
/// input and the last `outputs mod 4` outputs are added one by one. Then
/// the scalar requantisation, and `act` as in [`dense_at`].
#[cfg(all(target_arch = "arm", feature = "dsp"))]
fn dense_dsp(
    lin: &QLinear<'_>,
    input: &[i8],
    outputs: usize,
    out: &mut [i8],
    act: Fused<'_>,
) -> Result<()> {
    use super::arm;
    let n_in = input.len();
    let needed = n_in.checked_mul(outputs).ok_or(Error::SizeOverflow)?;
    let w = lin.weight.get(..needed).ok_or(Error::KernelLength {
        what: "int8 dense weight",
    })?;
    let out = out.get_mut(..outputs).ok_or(Error::KernelLength {
        what: "int8 dense output",
    })?;
    if n_in / 2 > DSP_PAIRS || outputs == 0 {
        return dense_from(0, lin, input, outputs, out, act);
    }
    let zp = lin.in_zp;
    // Zeroed only as large as needed (a head's 32 pairs, or the most).
    let (mut few, mut many);
    let packed: &mut [u32] = if n_in / 2 <= FEW_PAIRS {
        few = [0u32; FEW_PAIRS];
        &mut few
    } else {
        many = [0u32; DSP_PAIRS];
        &mut many
    };
    let (two, odd) = input.as_chunks::<2>();
    let xp = packed.get_mut(..two.len()).ok_or(Error::SizeOverflow)?;
    for (p, x) in xp.iter_mut().zip(two) {
        *p = arm::pair(i32::from(x[0]) - zp, i32::from(x[1]) - zp);
    }
    let xp = &*xp;
    // the rows of the odd last input, if any
    let last = odd.first().map(|&x| {
        (
            i32::from(x) - zp,
            w.get((n_in - 1) * outputs..).unwrap_or(&[]),
        )
    });
    let quads = outputs / 4;
    for q in 0..quads {
        let o = 4 * q;
        let sums = arm::dense_quad(xp, w, outputs, o);
        for (j, sum) in sums.into_iter().enumerate() {
            let mut acc = lin
                .bias
                .get(o + j)
                .ok_or(Error::KernelLength {
                    what: "int8 dense bias",
                })?
                .wrapping_add(sum);
            if let Some((xv, row)) = last {
                let wv = row.get(o + j).map_or(0, |&w| i32::from(w as i8));
                acc = acc.wrapping_add(xv * wv);
            }
            *out.get_mut(o + j).ok_or(Error::KernelLength {
                what: "int8 dense output",
            })? = act.one(requant(acc, lin, o + j)?);
        }
    }
    dense_from(4 * quads, lin, input, outputs, out, act)
}

/// [`dense`] with AVX2 sums ([`super::x86::dense_block`]: 64, 32 or 16
/// outputs per pass over the inputs), then the bias and the requantisation
/// per output as in [`dense`]. Only for a CPU with AVX2 and an int8 input
/// zero point; lengths are checked up front.
#[cfg(target_arch = "x86_64")]
fn dense_avx2(lin: &QLinear<'_>, input: &[i8], outputs: usize, out: &mut [i8]) -> Result<()> {
    use super::x86::DENSE_LANES as L;
    let (w, out) = simd_slices(lin, input, outputs, out)?;
    let mut o0 = 0;
    while o0 < outputs {
        let left = outputs - o0;
        // SAFETY: `dense_avx2` runs only where the CPU has AVX2, with an int8
        // zero point (both checked by `dense_at`).
        o0 += unsafe {
            if left > 2 * L {
                block::<4>(lin, input, w, o0, out)
            } else if left > L {
                block::<2>(lin, input, w, o0, out)
            } else {
                block::<1>(lin, input, w, o0, out)
            }
        }?;
    }
    Ok(())
}

/// The weights (`input.len() x outputs`) and the outputs the SIMD paths
/// read and write, checked once up front.
#[cfg(target_arch = "x86_64")]
fn simd_slices<'a, 'o>(
    lin: &QLinear<'a>,
    input: &[i8],
    outputs: usize,
    out: &'o mut [i8],
) -> Result<(&'a [u8], &'o mut [i8])> {
    let needed = input
        .len()
        .checked_mul(outputs)
        .ok_or(Error::SizeOverflow)?;
    let w = lin.weight.get(..needed).ok_or(Error::KernelLength {
        what: "int8 dense weight",
    })?;
    let out = out.get_mut(..outputs).ok_or(Error::KernelLength {
        what: "int8 dense output",
    })?;
    Ok((w, out))
}

/// [`dense`] with VNNI sums ([`super::x86_vnni::dense_block`]: 32
/// outputs per pass over the inputs), `sum_i w[i] * (x[i] - zp) = sum_i
/// w[i] * (x[i] + 128) - (128 + zp) * sum_i w[i]` (modulo 2^32), then the
/// bias and the requantisation per output as in [`dense`]. Only with an
/// encoding `enc` the CPU has; any weight and zero point.
#[cfg(target_arch = "x86_64")]
fn dense_vnni(
    enc: super::x86_vnni::Vnni,
    lin: &QLinear<'_>,
    input: &[i8],
    outputs: usize,
    out: &mut [i8],
) -> Result<()> {
    use super::x86_vnni::{DENSE_OUTPUTS, dense_block};
    let (w, out) = simd_slices(lin, input, outputs, out)?;
    let offset = lin.in_zp.wrapping_add(128);
    for (block, dst) in out.chunks_mut(DENSE_OUTPUTS).enumerate() {
        let o0 = block * DENSE_OUTPUTS;
        // SAFETY: `dense_at` calls this only with an encoding the CPU has.
        let (products, sums) = unsafe { dense_block(enc, input, w, outputs, o0) };
        let mut v = [0i32; DENSE_OUTPUTS];
        for (j, ((v, &p), &s)) in v
            .iter_mut()
            .zip(&products)
            .zip(&sums)
            .enumerate()
            .take(dst.len())
        {
            let b = lin.bias.get(o0 + j).ok_or(Error::KernelLength {
                what: "int8 dense bias",
            })?;
            let r = super::requant::params(lin, o0 + j)?;
            let acc = b.wrapping_add(p).wrapping_sub(offset.wrapping_mul(s));
            *v = super::requant::rescale(acc, r, lin.out_zp);
        }
        for (o, &v) in dst.iter_mut().zip(&v) {
            *o = super::requant::clamp_int8(v);
        }
    }
    Ok(())
}

/// Outputs `o0..` (up to `16 V` of them) of [`dense_avx2`]; returns how
/// many.
///
/// # Safety
/// The CPU must support AVX2 and `lin.in_zp` must be an int8.
#[cfg(target_arch = "x86_64")]
unsafe fn block<const V: usize>(
    lin: &QLinear<'_>,
    input: &[i8],
    w: &[u8],
    o0: usize,
    out: &mut [i8],
) -> Result<usize> {
    let outputs = out.len();
    // SAFETY: the caller's.
    let acc = unsafe { super::x86::dense_block::<V>(input, lin.in_zp, w, outputs, o0) };
    let n = (V * super::x86::DENSE_LANES).min(outputs.saturating_sub(o0));
    let dst = out.get_mut(o0..o0 + n).ok_or(Error::KernelLength {
        what: "int8 dense output",
    })?;
    let mut v = [[0i32; super::x86::DENSE_LANES]; V];
    for (j, (v, &a)) in v
        .as_flattened_mut()
        .iter_mut()
        .zip(acc.as_flattened())
        .take(n)
        .enumerate()
    {
        let b = lin.bias.get(o0 + j).ok_or(Error::KernelLength {
            what: "int8 dense bias",
        })?;
        let r = super::requant::params(lin, o0 + j)?;
        *v = super::requant::rescale(b.wrapping_add(a), r, lin.out_zp);
    }
    for (o, &v) in dst.iter_mut().zip(v.as_flattened()) {
        *o = super::requant::clamp_int8(v);
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::quant::kernels::testing::{self, Fixture, Int8s, oracle};

    /// The kernel at every level this machine runs ([`dense`] first): all
    /// must return the same result and, when it is `Ok`, write the same
    /// outputs (each level starts from differently filled outputs). Returns
    /// that result.
    fn at_every_level(lin: &QLinear<'_>, x: &[i8], outputs: usize, out: &mut [i8]) -> Result<()> {
        testing::at_every_level(out, |level, out| {
            dense_at(level, lin, x, outputs, out, Fused::Floor(i8::MIN))
        })
    }

    /// The product written out: an exact accumulator per output, then the
    /// oracle.
    fn reference(f: &Fixture, in_zp: i32, out_zp: i32, x: &[i8], out: &mut [i8]) {
        let outputs = out.len();
        for (j, o) in out.iter_mut().enumerate() {
            let mut acc = f.bias(j);
            for (i, &xi) in x.iter().enumerate() {
                acc += f.weight(i * outputs + j) * (i64::from(xi) - i64::from(in_zp));
            }
            *o = oracle(acc, f.requant(j), out_zp);
        }
    }

    fn check(inputs: usize, outputs: usize, in_zp: i32, out_zp: i32, scale: f64, seed: u32) {
        let mut g = Int8s::new(seed);
        let weights: [i8; 4096] = core::array::from_fn(|_| g.weight());
        let bias: [i32; 64] = core::array::from_fn(|j| (j as i32 % 7 - 3) * 1_531);
        let scales: [f64; 64] = core::array::from_fn(|j| scale * (1.0 + j as f64 / 64.0));
        let f = Fixture::new(
            &weights[..inputs * outputs],
            &bias[..outputs],
            &scales[..outputs],
            in_zp,
            out_zp,
        );
        let x: [i8; 128] = core::array::from_fn(|_| g.int8());
        let x = &x[..inputs];
        let (mut got, mut want) = ([0i8; 64], [0i8; 64]);
        at_every_level(&f.lin(), x, outputs, &mut got[..outputs]).unwrap();
        reference(&f, in_zp, out_zp, x, &mut want[..outputs]);
        assert_eq!(
            got[..outputs],
            want[..outputs],
            "{inputs} x {outputs}, zp {in_zp}/{out_zp}"
        );
    }

    #[test]
    fn matches_the_reference_across_block_boundaries() {
        // Fewer than, exactly, and more than one block of 16 outputs.
        for (inputs, outputs) in [(1, 1), (7, 5), (20, 16), (33, 17), (64, 40), (100, 33)] {
            check(inputs, outputs, 0, 0, 0.003, inputs as u32);
            check(inputs, outputs, -128, 127, 0.002, outputs as u32);
            check(inputs, outputs, 45, -60, 0.004, 99);
        }
    }

    #[test]
    fn saturates_at_both_ends_of_int8() {
        check(50, 20, 3, 0, 0.5, 10);
        let f = Fixture::new(&[127, -127, 127, -127], &[0, 0], &[1.0, 1.0], -128, 0);
        let mut out = [0i8; 2];
        // Inputs [127, 127] - (-128) = 255 each: 255 * 127 * 2 and -255 * 127 * 2.
        at_every_level(&f.lin(), &[127, 127], 2, &mut out).unwrap();
        assert_eq!(out, [127, -128]);
    }

    #[test]
    fn by_hand() {
        // W = [[1, 2, 3], [4, 5, 6]] ([in=2, out=3]), b = [1, -1, 0], x = [1, -2],
        // scale 1, zero points 0: y = [1 - 8 + 1, 2 - 10 - 1, 3 - 12] = [-6, -9, -9].
        let f = Fixture::new(&[1, 2, 3, 4, 5, 6], &[1, -1, 0], &[1.0; 3], 0, 0);
        let mut out = [0i8; 3];
        at_every_level(&f.lin(), &[1, -2], 3, &mut out).unwrap();
        assert_eq!(out, [-6, -9, -9]);
        // The input zero point shifts x: x - 1 = [0, -3] -> [1 - 12, -1 - 15, 0 - 18].
        let f = Fixture::new(&[1, 2, 3, 4, 5, 6], &[1, -1, 0], &[1.0; 3], 1, 0);
        at_every_level(&f.lin(), &[1, -2], 3, &mut out).unwrap();
        assert_eq!(out, [-11, -16, -18]);
    }

    #[test]
    fn wrong_lengths_are_kernel_length_errors() {
        let f = Fixture::new(&[1; 6], &[0; 3], &[1.0; 3], 0, 0);
        let mut out = [0i8; 3];
        let e = at_every_level(&f.lin(), &[1, 2, 3], 3, &mut out).unwrap_err();
        assert_eq!(
            e,
            Error::KernelLength {
                what: "int8 dense weight"
            }
        );
        let e = at_every_level(&f.lin(), &[1, 2], 3, &mut out[..2]).unwrap_err();
        assert_eq!(
            e,
            Error::KernelLength {
                what: "int8 dense output"
            }
        );
        let f = Fixture::new(&[1; 6], &[0; 2], &[1.0; 2], 0, 0);
        let e = at_every_level(&f.lin(), &[1, 2], 3, &mut out).unwrap_err();
        assert_eq!(
            e,
            Error::KernelLength {
                what: "int8 dense bias"
            }
        );
    }
}
