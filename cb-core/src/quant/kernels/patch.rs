//! What the SIMD int8 convolutions (and the x86 dense kernels, for
//! [`fold_bias`]) share: their up-front checks
//! ([`checked`]), the patch gather ([`gather`]), the zero-point fold of the
//! bias ([`fold_bias`]) and the blocking of channels and positions.

use crate::error::{Error, Result};
use crate::kernels::conv2d::Conv2dShape;
use crate::quant::linear::QLinear;

/// Output channels the AVX2 path computes together; wider layers gather each
/// patch once per group of them.
#[cfg(target_arch = "x86_64")]
pub(super) const GROUP: usize = 64;

/// Output positions whose accumulators the AVX2 path keeps (with [`GROUP`]:
/// 4 KiB of stack) before requantising them a channel at a time, so that the
/// channel's rescale stays in registers across them.
#[cfg(target_arch = "x86_64")]
pub(super) const POSITIONS: usize = 16;

#[cfg(any(target_arch = "x86_64", all(target_arch = "arm", feature = "dsp")))]
pub(super) const PATCH: Error = Error::KernelLength {
    what: "int8 conv2d patch buffer",
};
#[cfg(any(target_arch = "x86_64", all(target_arch = "arm", feature = "dsp")))]
const INPUT: Error = Error::KernelLength {
    what: "int8 conv2d input",
};
#[cfg(any(target_arch = "x86_64", all(target_arch = "arm", feature = "dsp")))]
pub(super) const OUTPUT: Error = Error::KernelLength {
    what: "int8 conv2d output",
};

/// The sizes and slices a SIMD convolution checks before its loops.
#[cfg(any(target_arch = "x86_64", all(target_arch = "arm", feature = "dsp")))]
pub(super) struct Checked<'a> {
    /// Output width.
    pub(super) ow: usize,
    /// Patch length `in_c * kh * kw`.
    pub(super) k: usize,
    /// Output positions `oh * ow`.
    pub(super) plane: usize,
    /// The input, exactly `in_c * in_h * in_w` values.
    pub(super) x: &'a [i8],
    /// The weights, exactly `out_c * k` bytes.
    pub(super) weight: &'a [u8],
    /// Output values `out_c * plane` (the DSP path slices its output to
    /// them; the x86 paths index by channel and position).
    #[cfg_attr(target_arch = "x86_64", allow(dead_code))]
    pub(super) outputs: usize,
}

/// [`Checked`] for `s`, or the error the kernel returns (also for a patch
/// buffer of `col` values shorter than a patch, or an output of `out` values
/// shorter than the layer's, as the scalar kernel).
#[cfg(any(target_arch = "x86_64", all(target_arch = "arm", feature = "dsp")))]
pub(super) fn checked<'a>(
    s: &Conv2dShape,
    lin: &QLinear<'a>,
    input: &'a [i8],
    col: usize,
    out: usize,
) -> Result<Checked<'a>> {
    let [oh, ow] = s.out_hw().ok_or(Error::SizeOverflow)?;
    let k = s.patch_len().ok_or(Error::SizeOverflow)?;
    let plane = oh.checked_mul(ow).ok_or(Error::SizeOverflow)?;
    let input_len = s
        .in_c
        .checked_mul(s.in_h)
        .and_then(|n| n.checked_mul(s.in_w))
        .ok_or(Error::SizeOverflow)?;
    let weights = s.out_c.checked_mul(k).ok_or(Error::SizeOverflow)?;
    let outputs = s.out_c.checked_mul(plane).ok_or(Error::SizeOverflow)?;
    if col < k {
        return Err(PATCH);
    }
    if out < outputs {
        return Err(OUTPUT);
    }
    Ok(Checked {
        ow,
        k,
        plane,
        x: input.get(..input_len).ok_or(INPUT)?,
        weight: lin.weight.get(..weights).ok_or(Error::KernelLength {
            what: "int8 conv2d weight",
        })?,
        outputs,
    })
}

/// Channel `c0 + c`'s weight sum in `sums[c]` to `bias - zp * sum`
/// (wrapping): the part of `sum_i w[i] * (x[i] - zp)` that does not depend
/// on the input, once per call (`zp` is the input zero point, plus the
/// offset a kernel adds to the input). A short bias is reported as a
/// convolution's: the dense kernels check their biases before calling it.
#[cfg(target_arch = "x86_64")]
pub(super) fn fold_bias(lin: &QLinear<'_>, c0: usize, sums: &mut [i32], zp: i32) -> Result<()> {
    for (c, b) in sums.iter_mut().enumerate() {
        let bias = lin.bias.get(c0 + c).ok_or(Error::KernelLength {
            what: "int8 conv2d bias",
        })?;
        *b = bias.wrapping_sub(zp.wrapping_mul(*b));
    }
    Ok(())
}

/// The patch of output position `[oy, ox]` in `col` (`k` bytes), the values
/// [`conv2d`] gathers: a tap outside the input reads `pad`. A patch whose
/// kernel rows all lie inside the input rows is copied a row at a time
/// ([`gather_inside`]); others tap by tap.
#[cfg(any(target_arch = "x86_64", all(target_arch = "arm", feature = "dsp")))]
pub(super) fn gather(
    s: &Conv2dShape,
    x: &[i8],
    [oy, ox]: [usize; 2],
    pad: i8,
    col: &mut [i8],
) -> Result<()> {
    let [kh, kw] = s.kernel;
    let (y0, x0) = (oy * s.stride[0], ox * s.stride[1]);
    let plane = s.in_h * s.in_w;
    if let (Some(ys), Some(xs)) = (y0.checked_sub(s.padding[0]), x0.checked_sub(s.padding[1]))
        && ys + kh <= s.in_h
        && xs + kw <= s.in_w
    {
        let start = ys * s.in_w + xs;
        let g = Inside {
            start,
            plane,
            in_w: s.in_w,
            in_c: s.in_c,
            kh,
        };
        return match kw {
            1 => gather_inside::<1>(g, x, col),
            2 => gather_inside::<2>(g, x, col),
            3 => gather_inside::<3>(g, x, col),
            4 => gather_inside::<4>(g, x, col),
            5 => gather_inside::<5>(g, x, col),
            6 => gather_inside::<6>(g, x, col),
            7 => gather_inside::<7>(g, x, col),
            8 => gather_inside::<8>(g, x, col),
            _ => {
                let mut rows = col.chunks_exact_mut(kw.max(1));
                for c in 0..s.in_c {
                    for ky in 0..kh {
                        let at = start + c * plane + ky * s.in_w;
                        let src = x.get(at..at + kw).ok_or(INPUT)?;
                        rows.next().ok_or(PATCH)?.copy_from_slice(src);
                    }
                }
                Ok(())
            }
        };
    }
    let mut rows = col.chunks_exact_mut(kw.max(1));
    for c in 0..s.in_c {
        let channel = x.get(c * plane..(c + 1) * plane).ok_or(INPUT)?;
        for ky in 0..kh {
            let row = rows.next().ok_or(PATCH)?;
            let line = (y0 + ky)
                .checked_sub(s.padding[0])
                .filter(|&y| y < s.in_h)
                .and_then(|y| channel.get(y * s.in_w..(y + 1) * s.in_w));
            match line {
                None => row.fill(pad),
                Some(line) => {
                    for (kx, v) in row.iter_mut().enumerate() {
                        *v = (x0 + kx)
                            .checked_sub(s.padding[1])
                            .and_then(|ix| line.get(ix))
                            .copied()
                            .unwrap_or(pad);
                    }
                }
            }
        }
    }
    Ok(())
}

/// Where an inside patch starts and how its rows are spaced.
#[cfg(any(target_arch = "x86_64", all(target_arch = "arm", feature = "dsp")))]
#[derive(Clone, Copy)]
struct Inside {
    /// Index of the patch's top-left tap in the first channel.
    start: usize,
    plane: usize,
    in_w: usize,
    in_c: usize,
    kh: usize,
}

/// [`gather`] for a patch inside the input with `KW`-wide kernel rows: one
/// fixed-size copy per row.
#[cfg(any(target_arch = "x86_64", all(target_arch = "arm", feature = "dsp")))]
fn gather_inside<const KW: usize>(g: Inside, x: &[i8], col: &mut [i8]) -> Result<()> {
    let mut rows = col.as_chunks_mut::<KW>().0.iter_mut();
    for c in 0..g.in_c {
        let mut at = g.start + c * g.plane;
        for _ in 0..g.kh {
            let src = x
                .get(at..)
                .and_then(|r| r.first_chunk::<KW>())
                .ok_or(INPUT)?;
            *rows.next().ok_or(PATCH)? = *src;
            at += g.in_w;
        }
    }
    Ok(())
}
