//! int8 2-D convolution (cross-correlation, as burn's `Conv2d`), one output
//! position at a time: gather the patch, then one dot product per channel.
//!
//! [`conv2d`] is the scalar kernel (the oracle of the others); [`conv2d_at`]
//! runs the AVX2 dot products of [`super::x86`] instead where the level asks
//! for them and the CPU has them, the VNNI blocks of `conv2d_vnni.rs` (four positions
//! against four channels) at [`Level::AvxVnni`] and [`Level::Avx512Vnni`], and with the
//! `dsp` feature on ARM the SXTB16 / SMLAD ones of [`super::arm`] (what the
//! Cortex-M4 firmware runs; `conv2d_dsp.rs`). All give the same int32 accumulators and the
//! same int8 outputs.

use super::activation::Fused;
use super::requant::requant;

#[cfg(target_arch = "x86_64")]
use super::patch::{Checked, OUTPUT, PATCH, checked, gather};
#[cfg(target_arch = "x86_64")]
use super::patch::{GROUP, POSITIONS, fold_bias};
use crate::error::{Error, Result};
use crate::kernels::conv2d::Conv2dShape;
use crate::quant::linear::QLinear;
use crate::simd::Level;

/// `sum_i w[i] * (x[i] - zp)` with TFLM's wrapping int32 accumulator (also
/// the scalar dense kernel's).
pub(super) fn dot(w: &[u8], x: &[i8], zp: i32) -> i32 {
    // At most 2^31 / (127 * 255) = 66,000 terms fit; validated patch and
    // feature lengths are far below, and wrapping is TFLM's behaviour anyway.
    w.iter().zip(x).fold(0i32, |acc, (&w, &x)| {
        acc.wrapping_add(i32::from(w as i8) * (i32::from(x) - zp))
    })
}

/// Convolution: `input` `[in_c, in_h, in_w]`, `out` `[out_c, out_h, out_w]`,
/// weight burn's `[out_c, in_c, kh, kw]`, `col` at least `in_c * kh * kw`
/// bytes for one gathered patch. Padding taps read the input zero point (real
/// zero), so they add nothing to the accumulator.
// Out of line on purpose: inlined into the forward pass it takes about 9%
// more instructions per frame on the Cortex-M4 firmware (QEMU counts).
#[inline(never)]
pub(crate) fn conv2d(
    s: &Conv2dShape,
    lin: &QLinear<'_>,
    input: &[i8],
    col: &mut [i8],
    out: &mut [i8],
) -> Result<()> {
    let [oh, ow] = s.out_hw().ok_or(Error::SizeOverflow)?;
    let [kh, kw] = s.kernel;
    // Checked at load time (`Conv2dShape::patch_len`). Recomputed unchecked:
    // the checked form costs about 8% more instructions per frame on the
    // Cortex-M4 firmware, and wrapping cannot panic. (Every slice below is
    // still read through `get`.)
    let k = s.in_c.wrapping_mul(kh).wrapping_mul(kw);
    let col = col.get_mut(..k).ok_or(Error::KernelLength {
        what: "int8 conv2d patch buffer",
    })?;
    let pad = lin.in_zp.clamp(-128, 127) as i8;
    let plane = oh * ow;
    for oy in 0..oh {
        for ox in 0..ow {
            let mut slot = col.iter_mut();
            for c in 0..s.in_c {
                for ky in 0..kh {
                    let iy = (oy * s.stride[0] + ky).checked_sub(s.padding[0]);
                    for kx in 0..kw {
                        let ix = (ox * s.stride[1] + kx).checked_sub(s.padding[1]);
                        let v = match (iy, ix) {
                            (Some(y), Some(x)) if y < s.in_h && x < s.in_w => *input
                                .get((c * s.in_h + y) * s.in_w + x)
                                .ok_or(Error::KernelLength {
                                    what: "int8 conv2d input",
                                })?,
                            _ => pad,
                        };
                        *slot.next().ok_or(Error::KernelLength {
                            what: "int8 conv2d patch buffer",
                        })? = v;
                    }
                }
            }
            for oc in 0..s.out_c {
                let w = lin
                    .weight
                    .get(oc * k..(oc + 1) * k)
                    .ok_or(Error::KernelLength {
                        what: "int8 conv2d weight",
                    })?;
                let b = lin.bias.get(oc).ok_or(Error::KernelLength {
                    what: "int8 conv2d bias",
                })?;
                let acc = b.wrapping_add(dot(w, col, lin.in_zp));
                *out.get_mut(oc * plane + oy * ow + ox)
                    .ok_or(Error::KernelLength {
                        what: "int8 conv2d output",
                    })? = requant(acc, lin, oc)?;
            }
        }
    }
    Ok(())
}

/// [`conv2d`] with the multiply-accumulate loops of `level` (a level this
/// machine does not support runs the scalar kernel), then the activation
/// `act` on every output: a ReLU or a leaky ReLU that follows the layer,
/// fused (`Fused::Floor(i8::MIN)` for none). Bit for bit [`conv2d`]'s outputs, then
/// the activation's.
pub(crate) fn conv2d_at(
    level: Level,
    s: &Conv2dShape,
    lin: &QLinear<'_>,
    input: &[i8],
    col: &mut [i8],
    out: &mut [i8],
    act: Fused<'_>,
) -> Result<()> {
    // The DSP path applies the activation as it writes its outputs.
    #[cfg(all(target_arch = "arm", feature = "dsp"))]
    if super::conv2d_dsp::conv2d_dsp(s, lin, input, col, out, act)? {
        return Ok(());
    }
    unfused(level, s, lin, input, col, out)?;
    let n = s
        .positions()
        .and_then(|p| p.checked_mul(s.out_c))
        .ok_or(Error::SizeOverflow)?;
    let out = out.get_mut(..n).ok_or(Error::KernelLength {
        what: "int8 conv2d output",
    })?;
    act.apply(out);
    Ok(())
}

/// [`conv2d_at`]'s convolution, without the activation.
fn unfused(
    level: Level,
    s: &Conv2dShape,
    lin: &QLinear<'_>,
    input: &[i8],
    col: &mut [i8],
    out: &mut [i8],
) -> Result<()> {
    #[cfg(target_arch = "x86_64")]
    if let Some(enc) = crate::simd::vnni(level)
        && super::conv2d_vnni::conv2d_vnni(enc, s, lin, input, col, out)?
    {
        return Ok(());
    }
    #[cfg(target_arch = "x86_64")]
    if crate::simd::avx2(level) {
        return conv2d_avx2(s, lin, input, col, out);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = level;
    conv2d(s, lin, input, col, out)
}

/// Requantise the accumulators of positions `p0..p0 + m` (`acc[j * GROUP +
/// c]`: position `p0 + j`, channel `c`) into `outs` (`plane` outputs per
/// channel), with channel `c`'s folded bias `base[c]` and rescale `rq[c]`:
/// a channel at a time, so that its rescale stays in registers.
#[cfg(target_arch = "x86_64")]
#[allow(clippy::too_many_arguments)]
fn requantise_block(
    lin: &QLinear<'_>,
    base: &[i32],
    rq: &[crate::blob::Requant],
    acc: &[i32; GROUP * POSITIONS],
    outs: &mut [i8],
    plane: usize,
    p0: usize,
    m: usize,
) -> Result<()> {
    use super::requant::{clamp_int8, rescale};
    for (c, ((&b, &r), dst)) in base
        .iter()
        .zip(rq.iter())
        .zip(outs.chunks_exact_mut(plane))
        .enumerate()
    {
        let dst = dst.get_mut(p0..p0 + m).ok_or(OUTPUT)?;
        let mut v = [0i32; POSITIONS];
        let accs = acc.iter().skip(c).step_by(GROUP);
        if r.shift <= 0 && r.multiplier != i32::MIN {
            // The same loop; in this branch the compiler knows the
            // rescale's left shift is 0 and drops its cases for a
            // left shift and for `multiplier == i32::MIN`.
            for (v, a) in v.iter_mut().zip(accs) {
                *v = rescale(b.wrapping_add(*a), r, lin.out_zp);
            }
        } else {
            for (v, a) in v.iter_mut().zip(accs) {
                *v = rescale(b.wrapping_add(*a), r, lin.out_zp);
            }
        }
        for (o, &v) in dst.iter_mut().zip(&v) {
            *o = clamp_int8(v);
        }
    }
    Ok(())
}

/// [`conv2d`] with AVX2 dot products; only for a CPU with AVX2.
///
/// Per output channel `c` it uses `sum_i w[i] * (x[i] - zp) = sum_i w[i] *
/// x[i] - zp * sum_i w[i]` (modulo 2^32, as the scalar kernel's wrapping
/// accumulator): `bias[c] - zp * sum_i w[i]` is computed once per call, the
/// patch sum `sum_i w[i] * x[i]` per position ([`super::x86::dot_rows`]).
/// Padding taps hold the clamped zero point, as in the scalar kernel, and
/// so contribute `w * (pad - zp)` in both. Lengths are checked up front; a
/// weight of -128 (which the plan rejects) runs the scalar kernel.
#[cfg(target_arch = "x86_64")]
fn conv2d_avx2(
    s: &Conv2dShape,
    lin: &QLinear<'_>,
    input: &[i8],
    col: &mut [i8],
    out: &mut [i8],
) -> Result<()> {
    use super::x86;
    let Checked {
        ow,
        k,
        plane,
        x,
        weight,
        ..
    } = checked(s, lin, input, col.len(), out.len())?;
    if k == 0 || plane == 0 {
        return conv2d(s, lin, input, col, out);
    }
    let pad = lin.in_zp.clamp(-128, 127) as i8;
    let mut base = [0i32; GROUP];
    let mut rq = [crate::blob::Requant {
        multiplier: 0,
        shift: 0,
    }; GROUP];
    // acc[j * GROUP + c]: position `p0 + j`, channel `c0 + c`.
    let mut acc = [0i32; GROUP * POSITIONS];
    // The patch when it is at most 16 bytes (`x86::dot_short_rows`).
    let mut short = [0i8; x86::HALF];
    let mut c0 = 0;
    while c0 < s.out_c {
        let n = GROUP.min(s.out_c - c0);
        let rows = weight
            .get(c0 * k..(c0 + n) * k)
            .ok_or(Error::KernelLength {
                what: "int8 conv2d weight",
            })?;
        let (Some(base), Some(rq)) = (base.get_mut(..n), rq.get_mut(..n)) else {
            return Err(Error::SizeOverflow);
        };
        // SAFETY: `conv2d_avx2` runs only where the CPU has AVX2.
        if unsafe { x86::row_sums(rows, k, base) } {
            return conv2d(s, lin, input, col, out);
        }
        fold_bias(lin, c0, base, lin.in_zp)?;
        for (c, r) in rq.iter_mut().enumerate() {
            *r = super::requant::params(lin, c0 + c)?;
        }
        let outs = out.get_mut(c0 * plane..(c0 + n) * plane).ok_or(OUTPUT)?;
        let patch = col.get_mut(..k).ok_or(PATCH)?;
        let mut p0 = 0;
        while p0 < plane {
            let m = POSITIONS.min(plane - p0);
            for (j, a) in acc.chunks_exact_mut(GROUP).take(m).enumerate() {
                let p = p0 + j;
                let a = a.get_mut(..n).unwrap_or(&mut []);
                let (Some(oy), Some(ox)) = (p.checked_div(ow), p.checked_rem(ow)) else {
                    return Err(Error::SizeOverflow);
                };
                let at = [oy, ox];
                if k <= x86::HALF {
                    gather(s, x, at, pad, short.get_mut(..k).ok_or(PATCH)?)?;
                    // SAFETY: as above.
                    unsafe { x86::dot_short_rows(&short, rows, k, a) };
                } else {
                    gather(s, x, at, pad, patch)?;
                    // SAFETY: as above.
                    unsafe { x86::dot_rows(patch, rows, k, a) };
                }
            }
            requantise_block(lin, base, rq, &acc, outs, plane, p0, m)?;
            p0 += m;
        }
        c0 += n;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::quant::kernels::testing::{self, Fixture, Int8s, oracle};

    /// The kernel at every level this machine runs ([`conv2d`] first): all
    /// must return the same result and, when it is `Ok`, write the same
    /// outputs (each level starts from differently filled outputs, so one
    /// that leaves an output unwritten disagrees). Returns that result.
    fn at_every_level(
        s: &Conv2dShape,
        lin: &QLinear<'_>,
        x: &[i8],
        col: &mut [i8],
        out: &mut [i8],
    ) -> Result<()> {
        testing::at_every_level(out, |level, out| {
            conv2d_at(level, s, lin, x, col, out, Fused::Floor(i8::MIN))
        })
    }

    fn shape(
        in_c: usize,
        hw: [usize; 2],
        out_c: usize,
        k: usize,
        s: usize,
        p: usize,
    ) -> Conv2dShape {
        Conv2dShape {
            in_c,
            in_h: hw[0],
            in_w: hw[1],
            out_c,
            kernel: [k, k],
            stride: [s, s],
            padding: [p, p],
        }
    }

    /// The convolution written out: every output, every tap, padding taps
    /// skipped (they are real zeros), an exact accumulator, then the oracle.
    fn reference(s: &Conv2dShape, f: &Fixture, in_zp: i32, out_zp: i32, x: &[i8], out: &mut [i8]) {
        let [oh, ow] = s.out_hw().unwrap();
        let [kh, kw] = s.kernel;
        for oc in 0..s.out_c {
            for oy in 0..oh {
                for ox in 0..ow {
                    let mut acc = f.bias(oc);
                    for c in 0..s.in_c {
                        for ky in 0..kh {
                            for kx in 0..kw {
                                let iy = (oy * s.stride[0] + ky) as isize - s.padding[0] as isize;
                                let ix = (ox * s.stride[1] + kx) as isize - s.padding[1] as isize;
                                if iy < 0
                                    || ix < 0
                                    || iy >= s.in_h as isize
                                    || ix >= s.in_w as isize
                                {
                                    continue;
                                }
                                let xv = x[(c * s.in_h + iy as usize) * s.in_w + ix as usize];
                                let w = f.weight(((oc * s.in_c + c) * kh + ky) * kw + kx);
                                acc += w * (i64::from(xv) - i64::from(in_zp));
                            }
                        }
                    }
                    out[(oc * oh + oy) * ow + ox] = oracle(acc, f.requant(oc), out_zp);
                }
            }
        }
    }

    /// Run the kernel and the reference on pseudo-random tensors.
    fn check(s: Conv2dShape, in_zp: i32, out_zp: i32, scale: f64, seed: u32) {
        let mut g = Int8s::new(seed);
        let k = s.patch_len().unwrap();
        let weights: [i8; 1024] = core::array::from_fn(|_| g.weight());
        let bias: [i32; 8] = core::array::from_fn(|c| (c as i32 - 3) * 977);
        let scales: [f64; 8] = core::array::from_fn(|c| scale * (1.0 + c as f64 / 8.0));
        let f = Fixture::new(
            &weights[..s.out_c * k],
            &bias[..s.out_c],
            &scales[..s.out_c],
            in_zp,
            out_zp,
        );
        let x: [i8; 512] = core::array::from_fn(|_| g.int8());
        let x = &x[..s.in_c * s.in_h * s.in_w];
        let n = s.out_c * s.positions().unwrap();
        let (mut got, mut want) = ([0i8; 512], [0i8; 512]);
        let mut col = [0i8; 128];
        at_every_level(&s, &f.lin(), x, &mut col, &mut got[..n]).unwrap();
        reference(&s, &f, in_zp, out_zp, x, &mut want[..n]);
        assert_eq!(
            got[..n],
            want[..n],
            "{s:?} zp {in_zp}/{out_zp} scale {scale}"
        );
    }

    #[test]
    fn matches_the_reference_loop() {
        check(shape(1, [5, 5], 1, 3, 1, 0), 0, 0, 0.01, 1);
        check(shape(2, [6, 7], 3, 3, 1, 0), -4, 9, 0.003, 2);
        check(shape(3, [7, 6], 4, 2, 1, 0), 100, -100, 0.002, 3);
    }

    #[test]
    fn padding_reads_the_input_zero_point_as_real_zero() {
        for in_zp in [-128, -1, 0, 37, 127] {
            check(shape(2, [4, 5], 2, 3, 1, 1), in_zp, 3, 0.004, 4);
            check(shape(1, [3, 3], 3, 5, 1, 2), in_zp, -20, 0.01, 5);
        }
    }

    #[test]
    fn strides_and_uneven_windows() {
        check(shape(2, [9, 8], 3, 3, 2, 0), 5, 0, 0.004, 6);
        check(shape(1, [8, 8], 2, 4, 3, 1), -7, 11, 0.006, 7);
        let mut s = shape(3, [7, 9], 2, 2, 1, 0);
        s.kernel = [3, 2];
        s.stride = [2, 3];
        s.padding = [1, 0];
        check(s, -30, -128, 0.005, 8);
    }

    #[test]
    fn saturates_at_both_ends_of_int8() {
        // A large rescale drives most outputs to -128 or 127.
        check(shape(2, [5, 5], 4, 3, 1, 1), 0, 0, 0.5, 9);
        let x = [127i8; 9];
        let f = Fixture::new(&[127; 18], &[0, -2_000_000], &[1.0, 1.0], -128, 0);
        let mut out = [0i8; 2];
        let mut col = [0i8; 9];
        at_every_level(
            &shape(1, [3, 3], 2, 3, 1, 0),
            &f.lin(),
            &x,
            &mut col,
            &mut out,
        )
        .unwrap();
        assert_eq!(out, [127, -128]);
    }

    #[test]
    fn by_hand() {
        // x = [[1,2,3],[4,5,6],[7,8,9]], w = [[1,0],[0,-1]], bias 1, scale 1,
        // zero points 0: y = [[1-5, 2-6], [4-8, 5-9]] + 1 = -3 everywhere.
        let f = Fixture::new(&[1, 0, 0, -1], &[1], &[1.0], 0, 0);
        let mut out = [0i8; 4];
        let mut col = [0i8; 4];
        let x = [1, 2, 3, 4, 5, 6, 7, 8, 9];
        at_every_level(
            &shape(1, [3, 3], 1, 2, 1, 0),
            &f.lin(),
            &x,
            &mut col,
            &mut out,
        )
        .unwrap();
        assert_eq!(out, [-3; 4]);
    }

    #[test]
    fn wrong_lengths_are_kernel_length_errors() {
        let s = shape(1, [3, 3], 1, 2, 1, 0);
        let f = Fixture::new(&[1, 0, 0], &[0], &[1.0], 0, 0);
        let (x, mut col, mut out) = ([0i8; 9], [0i8; 4], [0i8; 4]);
        let e = at_every_level(&s, &f.lin(), &x, &mut col, &mut out).unwrap_err();
        assert_eq!(
            e,
            Error::KernelLength {
                what: "int8 conv2d weight"
            }
        );
        let f = Fixture::new(&[1, 0, 0, 1], &[0], &[1.0], 0, 0);
        let e = at_every_level(&s, &f.lin(), &x, &mut col[..3], &mut out).unwrap_err();
        assert_eq!(
            e,
            Error::KernelLength {
                what: "int8 conv2d patch buffer"
            }
        );
        let e = at_every_level(&s, &f.lin(), &x[..8], &mut col, &mut out).unwrap_err();
        assert_eq!(
            e,
            Error::KernelLength {
                what: "int8 conv2d input"
            }
        );
        let e = at_every_level(&s, &f.lin(), &x, &mut col, &mut out[..3]).unwrap_err();
        assert_eq!(
            e,
            Error::KernelLength {
                what: "int8 conv2d output"
            }
        );
    }
}
