//! int8 fully connected layer (and head).
//!
//! Weights `[out, in]` (int8 blobs from format version 3, TFLite's layout):
//! a dense layer is then a convolution at one position whose patch is the
//! whole input, and [`dense_at`] runs dot products of the input with weight
//! rows, as the convolution does: the VNNI rows of [`super::x86_vnni`] or
//! [`super::x86`]'s AVX2 rows where the level asks for them and the CPU has
//! them, and with the `dsp` feature on ARM the SXTB16 / SMLAD pairs of
//! [`super::arm`] (the firmware's), with the same int32 accumulators as the
//! scalar kernel ([`dense_scalar`]; the tests' oracle). Weights `[in, out]`
//! (format version 2) run the scalar [`dense_in_out`].

use super::activation::Fused;
use super::requant::requant;
use crate::error::{Error, Result};
use crate::quant::linear::{DenseLayout, QLinear};
use crate::simd::Level;

const WEIGHT: Error = Error::KernelLength {
    what: "int8 dense weight",
};
const BIAS: Error = Error::KernelLength {
    what: "int8 dense bias",
};
const OUTPUT: Error = Error::KernelLength {
    what: "int8 dense output",
};

/// The weights (`outputs x inputs`) and the outputs a dense kernel reads and
/// writes, checked up front with the biases, so that every kernel returns
/// the same error for the same wrong lengths.
fn checked<'a, 'o>(
    lin: &QLinear<'a>,
    inputs: usize,
    outputs: usize,
    out: &'o mut [i8],
) -> Result<(&'a [u8], &'o mut [i8])> {
    let needed = inputs.checked_mul(outputs).ok_or(Error::SizeOverflow)?;
    let w = lin.weight.get(..needed).ok_or(WEIGHT)?;
    let out = out.get_mut(..outputs).ok_or(OUTPUT)?;
    if outputs > 0 && lin.bias.get(outputs - 1).is_none() {
        return Err(BIAS);
    }
    Ok((w, out))
}

/// [`dense_scalar`] without an activation: the oracle the tests hold every
/// level to.
#[cfg(test)]
pub(crate) fn dense(lin: &QLinear<'_>, input: &[i8], outputs: usize, out: &mut [i8]) -> Result<()> {
    dense_scalar(lin, input, outputs, out, Fused::Floor(i8::MIN))
}

/// `out[j] = act(requant(bias[j] + sum_i w[j][i] * (input[i] - in_zp)))`
/// for `j < outputs`, weights `[out, in]`, with TFLM's wrapping int32
/// accumulators (the scalar kernel; `act` as in [`dense_at`]).
fn dense_scalar(
    lin: &QLinear<'_>,
    input: &[i8],
    outputs: usize,
    out: &mut [i8],
    act: Fused<'_>,
) -> Result<()> {
    let k = input.len();
    let (w, out) = checked(lin, k, outputs, out)?;
    for j in 0..outputs {
        let row = w.get(j * k..(j + 1) * k).ok_or(WEIGHT)?;
        let acc = lin
            .bias
            .get(j)
            .ok_or(BIAS)?
            .wrapping_add(super::conv2d::dot(row, input, lin.in_zp));
        *out.get_mut(j).ok_or(OUTPUT)? = act.one(requant(acc, lin, j)?);
    }
    Ok(())
}

/// Outputs accumulated together by [`dense_in_out`] (one row slice of the
/// weight per input).
const IN_OUT_BLOCK: usize = 16;

/// [`dense_scalar`] on weights `[in, out]` (int8 blobs of format version
/// 2), [`IN_OUT_BLOCK`] outputs at a time, each through `act`.
fn dense_in_out(
    lin: &QLinear<'_>,
    input: &[i8],
    outputs: usize,
    out: &mut [i8],
    act: Fused<'_>,
) -> Result<()> {
    let (w, out) = checked(lin, input.len(), outputs, out)?;
    let mut o0 = 0;
    while o0 < outputs {
        let n = IN_OUT_BLOCK.min(outputs - o0);
        let mut acc = [0i32; IN_OUT_BLOCK];
        for (j, a) in acc.iter_mut().take(n).enumerate() {
            *a = lin.bias.get(o0 + j).ok_or(BIAS)?;
        }
        for (i, &x) in input.iter().enumerate() {
            let xv = i32::from(x) - lin.in_zp;
            let start = i * outputs + o0;
            let row = w.get(start..start + n).ok_or(WEIGHT)?;
            for (a, &w) in acc.iter_mut().zip(row) {
                *a = a.wrapping_add(xv * i32::from(w as i8));
            }
        }
        for (j, &a) in acc.iter().take(n).enumerate() {
            *out.get_mut(o0 + j).ok_or(OUTPUT)? = act.one(requant(a, lin, o0 + j)?);
        }
        o0 += n;
    }
    Ok(())
}

/// The dense layer with weights in `layout`, with the multiply-accumulate
/// loops of `level` (a level this machine does not support runs the scalar
/// kernel), then the activation `act` on every output: a ReLU or a leaky
/// ReLU that follows the layer, fused (`Fused::Floor(i8::MIN)` for none).
/// Bit for bit [`dense_scalar`]'s outputs, then the activation's.
pub(crate) fn dense_at(
    level: Level,
    layout: DenseLayout,
    lin: &QLinear<'_>,
    input: &[i8],
    outputs: usize,
    out: &mut [i8],
    act: Fused<'_>,
) -> Result<()> {
    if layout == DenseLayout::InOut {
        return dense_in_out(lin, input, outputs, out, act);
    }
    // The DSP path applies the activation as it writes its outputs.
    #[cfg(all(target_arch = "arm", feature = "dsp"))]
    if dense_dsp(lin, input, outputs, out, act)? {
        return Ok(());
    }
    #[cfg(target_arch = "x86_64")]
    if let Some(enc) = crate::simd::vnni(level)
        && dense_vnni(enc, lin, input, outputs, out)?
    {
        act.apply(out.get_mut(..outputs).ok_or(OUTPUT)?);
        return Ok(());
    }
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2(level) && dense_avx2(lin, input, outputs, out)? {
        act.apply(out.get_mut(..outputs).ok_or(OUTPUT)?);
        return Ok(());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = level;
    dense_scalar(lin, input, outputs, out, act)
}

/// Expanded input words the DSP path keeps on the stack (2 KiB: 1,024
/// inputs; a layer zeroes only the part it uses); a longer input runs the
/// scalar kernel.
#[cfg(all(target_arch = "arm", feature = "dsp"))]
const DSP_WORDS: usize = 512;

/// [`dense_scalar`] on SXTB16 / SMLAD, for an ARMv7E-M core (the `dsp`
/// feature): the input minus its zero point is expanded once to int16
/// pairs ([`super::arm::expand`], as a convolution's patch), and each three
/// weight rows are dotted with it in one pass ([`super::arm::dot_three`]),
/// the last one or two rows by [`super::arm::dot`] or
/// [`super::arm::dot_pair`]; the last `inputs mod 4` inputs are added one by
/// one. Then the scalar requantisation, and `act`, as each output is
/// written. `Ok(false)`, writing nothing, for a layer it
/// does not take (an input zero point outside int8, no inputs, or more
/// than `2 DSP_WORDS` inputs in whole groups of four), which the caller
/// runs on the scalar kernel.
#[cfg(all(target_arch = "arm", feature = "dsp"))]
fn dense_dsp(
    lin: &QLinear<'_>,
    input: &[i8],
    outputs: usize,
    out: &mut [i8],
    act: Fused<'_>,
) -> Result<bool> {
    use super::arm;
    let zp = lin.in_zp;
    let k = input.len();
    let whole = k - k % 4;
    if k == 0 || whole / 2 > DSP_WORDS || !(-128..=127).contains(&zp) {
        return Ok(false);
    }
    let (w, out) = checked(lin, k, outputs, out)?;
    let mut buf = super::stack_buf::StackBuf::<u32, DSP_WORDS>::new();
    let xq = buf.zeroed(whole / 2).ok_or(Error::SizeOverflow)?;
    arm::expand(input, zp, xq);
    let xq = &*xq;
    let rest = input.get(whole..).unwrap_or(&[]);
    // The inputs past the last whole word, one by one.
    let tail = |row: &[u8]| super::conv2d::dot(row.get(whole..).unwrap_or(&[]), rest, zp);
    let mut emit = |j: usize, row: &[u8], sum: i32| -> Result<()> {
        let acc = lin
            .bias
            .get(j)
            .ok_or(BIAS)?
            .wrapping_add(sum)
            .wrapping_add(tail(row));
        *out.get_mut(j).ok_or(OUTPUT)? = act.one(requant(acc, lin, j)?);
        Ok(())
    };
    let mut triples = w.chunks_exact(3 * k);
    for (j, three) in triples.by_ref().enumerate() {
        let (d0, d1, d2) = arm::dot_three(three, k, xq).ok_or(WEIGHT)?;
        let rows = three.chunks_exact(k);
        for (i, (row, d)) in rows.zip([d0, d1, d2]).enumerate() {
            emit(3 * j + i, row, d)?;
        }
    }
    let left = triples.remainder();
    let first = outputs - left.len() / k;
    match left.len() / k {
        2 => {
            let (r0, r1) = left.split_at_checked(k).ok_or(WEIGHT)?;
            let (d0, d1) = arm::dot_pair(r0, r1, xq);
            emit(first, r0, d0)?;
            emit(first + 1, r1, d1)?;
        }
        1 => emit(first, left, arm::dot(left, xq))?,
        _ => {}
    }
    Ok(true)
}

/// Inputs the VNNI path copies to unsigned bytes on the stack (4 KiB; a
/// layer zeroes only the part it uses); a longer input runs the AVX2 rows.
#[cfg(target_arch = "x86_64")]
const VNNI_INPUTS: usize = 4096;

/// [`dense_scalar`] with VNNI sums ([`super::x86_vnni::dot_rows`]: four
/// rows at a time against the input offset to unsigned bytes, `u = x +
/// 128`, each row's weight sum beside it), `sum_i w[i] (x[i] - zp) = sum_i
/// w[i] u[i] - (128 + zp) sum_i w[i]` (modulo 2^32) over the whole 32-byte
/// chunks of the input, the last `inputs mod 32` inputs one by one, then
/// the bias and the scalar rescale per output. Any weight, and any zero
/// point the scalar kernel takes. `Ok(false)`, writing nothing, for fewer
/// than 32 inputs (the AVX2 rows are faster there) or more than
/// [`VNNI_INPUTS`]. Only with an encoding `enc` the CPU has.
#[cfg(target_arch = "x86_64")]
fn dense_vnni(
    enc: super::x86_vnni::Vnni,
    lin: &QLinear<'_>,
    input: &[i8],
    outputs: usize,
    out: &mut [i8],
) -> Result<bool> {
    use super::requant::{clamp_int8, params, rescale};
    use super::x86_vnni::{BLOCK, LANES, dot_rows};
    let k = input.len();
    if !(LANES..=VNNI_INPUTS).contains(&k) {
        return Ok(false);
    }
    let (w, out) = checked(lin, k, outputs, out)?;
    let whole = k - k % LANES;
    let mut buf = super::stack_buf::StackBuf::<u8, VNNI_INPUTS>::new();
    let u = buf.zeroed(whole).ok_or(Error::SizeOverflow)?;
    for (d, &x) in u.iter_mut().zip(input) {
        *d = (x as u8) ^ 0x80;
    }
    let u = &*u;
    let offset = lin.in_zp.wrapping_add(128);
    let rest = input.get(whole..).unwrap_or(&[]);
    for (g, (rows, dst)) in w.chunks(BLOCK * k).zip(out.chunks_mut(BLOCK)).enumerate() {
        // A last group of fewer than four rows repeats its first row in the
        // missing slots (their sums are not used).
        let mut it = rows.chunks_exact(k);
        let first = it.next().unwrap_or(&[]);
        let four = [
            first,
            it.next().unwrap_or(first),
            it.next().unwrap_or(first),
            it.next().unwrap_or(first),
        ];
        // SAFETY: `dense_at` calls this only with an encoding the CPU has.
        let (products, sums) = unsafe { dot_rows(enc, u, four) };
        for (j, (o, row)) in dst.iter_mut().zip(four).enumerate() {
            let c = g * BLOCK + j;
            let (Some(&p), Some(&s)) = (products.get(j), sums.get(j)) else {
                return Err(Error::SizeOverflow);
            };
            let tail = super::conv2d::dot(row.get(whole..).unwrap_or(&[]), rest, lin.in_zp);
            let acc = lin
                .bias
                .get(c)
                .ok_or(BIAS)?
                .wrapping_add(p)
                .wrapping_sub(offset.wrapping_mul(s))
                .wrapping_add(tail);
            *o = clamp_int8(rescale(acc, params(lin, c)?, lin.out_zp));
        }
    }
    Ok(true)
}

/// [`dense_scalar`] with AVX2 sums: per group of up to `GROUP` outputs, the rows'
/// weight sums fold the input zero point into the bias, as the convolution
/// does (`sum_i w[i] (x[i] - zp) = sum_i w[i] x[i] - zp sum_i w[i]`, modulo
/// 2^32), then [`super::x86::dot_rows`] (or `dot_short_rows` for at most 16
/// inputs) and the scalar rescale per output. `Ok(false)` for no inputs
/// (nothing written) or a weight of -128 (which the plan rejects), which
/// the caller then runs on the scalar kernel. Only for a CPU with AVX2.
#[cfg(target_arch = "x86_64")]
fn dense_avx2(lin: &QLinear<'_>, input: &[i8], outputs: usize, out: &mut [i8]) -> Result<bool> {
    use super::patch::{GROUP, fold_bias};
    use super::requant::{clamp_int8, params, rescale};
    use super::x86;
    let k = input.len();
    if k == 0 {
        return Ok(false);
    }
    let (w, out) = checked(lin, k, outputs, out)?;
    // (A -128 found in a later group leaves earlier groups' outputs
    // written; the scalar kernel the caller then runs writes them all.)
    let mut base = [0i32; GROUP];
    let mut acc = [0i32; GROUP];
    let mut short = [0i8; x86::HALF];
    if k <= x86::HALF {
        for (s, &x) in short.iter_mut().zip(input) {
            *s = x;
        }
    }
    for (g, (rows, dst)) in w.chunks(GROUP * k).zip(out.chunks_mut(GROUP)).enumerate() {
        let c0 = g * GROUP;
        let n = dst.len();
        let (Some(base), Some(acc)) = (base.get_mut(..n), acc.get_mut(..n)) else {
            return Err(Error::SizeOverflow);
        };
        // SAFETY: `dense_avx2` runs only where the CPU has AVX2 (checked by
        // `dense_at`); the slices are whole rows.
        if unsafe { x86::row_sums(rows, k, base) } {
            return Ok(false);
        }
        fold_bias(lin, c0, base, lin.in_zp)?;
        // SAFETY: as above.
        unsafe {
            if k <= x86::HALF {
                x86::dot_short_rows(&short, rows, k, acc);
            } else {
                x86::dot_rows(input, rows, k, acc);
            }
        }
        for (j, ((o, &b), &a)) in dst.iter_mut().zip(&*base).zip(&*acc).enumerate() {
            let r = params(lin, c0 + j)?;
            *o = clamp_int8(rescale(b.wrapping_add(a), r, lin.out_zp));
        }
    }
    Ok(true)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::quant::kernels::testing::{self, Fixture, Int8s, oracle};

    /// The kernel at every level this machine runs (the portable level
    /// first): all
    /// must return the same result and, when it is `Ok`, write the same
    /// outputs (each level starts from differently filled outputs). Returns
    /// that result.
    fn at_every_level(lin: &QLinear<'_>, x: &[i8], outputs: usize, out: &mut [i8]) -> Result<()> {
        testing::at_every_level(out, |level, out| {
            dense_at(
                level,
                DenseLayout::OutIn,
                lin,
                x,
                outputs,
                out,
                Fused::Floor(i8::MIN),
            )
        })
    }

    /// The product written out: an exact accumulator per output, then the
    /// oracle; weight `(j, i)` is at `index(j, i)`.
    fn reference(
        f: &Fixture,
        (in_zp, out_zp): (i32, i32),
        x: &[i8],
        out: &mut [i8],
        index: impl Fn(usize, usize) -> usize,
    ) {
        for (j, o) in out.iter_mut().enumerate() {
            let mut acc = f.bias(j);
            for (i, &xi) in x.iter().enumerate() {
                acc += f.weight(index(j, i)) * (i64::from(xi) - i64::from(in_zp));
            }
            *o = oracle(acc, f.requant(j), out_zp);
        }
    }

    fn check(inputs: usize, outputs: usize, in_zp: i32, out_zp: i32, scale: f64, seed: u32) {
        let mut g = Int8s::new(seed);
        let weights: [i8; 8192] = core::array::from_fn(|_| g.weight());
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
        let zps = (in_zp, out_zp);
        let (mut got, mut want) = ([0i8; 64], [0i8; 64]);
        at_every_level(&f.lin(), x, outputs, &mut got[..outputs]).unwrap();
        reference(&f, zps, x, &mut want[..outputs], |j, i| j * inputs + i);
        assert_eq!(
            got[..outputs],
            want[..outputs],
            "{inputs} x {outputs}, zp {in_zp}/{out_zp}"
        );
        // The same bytes read as `[in, out]` (format version 2's layout).
        let act = Fused::Floor(i8::MIN);
        dense_in_out(&f.lin(), x, outputs, &mut got[..outputs], act).unwrap();
        reference(&f, zps, x, &mut want[..outputs], |j, i| i * outputs + j);
        assert_eq!(
            got[..outputs],
            want[..outputs],
            "[in, out] {inputs} x {outputs}"
        );
    }

    #[test]
    fn matches_the_reference_across_block_boundaries() {
        // Fewer than, exactly, and more than one block of 16 outputs; inputs
        // of whole words and not, at most 16 (AVX2's short rows) and more,
        // with 0-3 groups of four past the DSP path's four-group passes
        // (27: 6 groups, 47: 11); output counts of every remainder mod 3
        // (the DSP path's triples, then a pair or a single row).
        for (inputs, outputs) in [
            (1, 1),
            (7, 5),
            (16, 3),
            (20, 16),
            (27, 4),
            (33, 17),
            (47, 8),
            (64, 40),
            (100, 33),
            (128, 64),
        ] {
            check(inputs, outputs, 0, 0, 0.003, inputs as u32);
            check(inputs, outputs, -128, 127, 0.002, outputs as u32);
            check(inputs, outputs, 45, -60, 0.004, 99);
        }
    }

    #[test]
    fn saturates_at_both_ends_of_int8() {
        check(50, 20, 3, 0, 0.5, 10);
        let f = Fixture::new(&[127, 127, -127, -127], &[0, 0], &[1.0, 1.0], -128, 0);
        let mut out = [0i8; 2];
        // Inputs [127, 127] - (-128) = 255 each: 255 * 127 * 2 and -255 * 127 * 2.
        at_every_level(&f.lin(), &[127, 127], 2, &mut out).unwrap();
        assert_eq!(out, [127, -128]);
    }

    #[test]
    fn by_hand() {
        // W = [[1, 4], [2, 5], [3, 6]] ([out=3, in=2]), b = [1, -1, 0], x = [1, -2],
        // scale 1, zero points 0: y = [1 - 8 + 1, 2 - 10 - 1, 3 - 12] = [-6, -9, -9].
        let f = Fixture::new(&[1, 4, 2, 5, 3, 6], &[1, -1, 0], &[1.0; 3], 0, 0);
        let mut out = [0i8; 3];
        at_every_level(&f.lin(), &[1, -2], 3, &mut out).unwrap();
        assert_eq!(out, [-6, -9, -9]);
        // The input zero point shifts x: x - 1 = [0, -3] -> [1 - 12, -1 - 15, 0 - 18].
        let f = Fixture::new(&[1, 4, 2, 5, 3, 6], &[1, -1, 0], &[1.0; 3], 1, 0);
        at_every_level(&f.lin(), &[1, -2], 3, &mut out).unwrap();
        assert_eq!(out, [-11, -16, -18]);
        // Version 2's `[in, out]` bytes of the same W give the same outputs.
        let f = Fixture::new(&[1, 2, 3, 4, 5, 6], &[1, -1, 0], &[1.0; 3], 1, 0);
        dense_in_out(&f.lin(), &[1, -2], 3, &mut out, Fused::Floor(i8::MIN)).unwrap();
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
