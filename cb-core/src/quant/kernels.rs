//! int8 kernels with int32 accumulators and TFLM requantisation. No float.

use super::fixed::multiply_by_quantized_multiplier;
use super::plan::QLinear;
use crate::blob::Requant;
use crate::error::{Error, Result};
use crate::kernels::conv2d::Conv2dShape;

fn requant(acc: i32, lin: &QLinear<'_>, channel: usize) -> Result<i8> {
    let r = Requant {
        multiplier: lin.multiplier.get(channel).ok_or(Error::KernelLength {
            what: "int8 requantisation multiplier",
        })?,
        shift: lin.shift.get(channel).ok_or(Error::KernelLength {
            what: "int8 requantisation shift",
        })?,
    };
    let v = multiply_by_quantized_multiplier(acc, r).saturating_add(lin.out_zp);
    Ok(v.clamp(-128, 127) as i8)
}

fn dot(w: &[u8], x: &[i8], zp: i32) -> i32 {
    // At most 2^31 / (127 * 255) = 66,000 terms fit; validated patch and
    // feature lengths are far below, and wrapping is TFLM's behaviour anyway.
    w.iter().zip(x).fold(0i32, |acc, (&w, &x)| {
        acc.wrapping_add(i32::from(w as i8) * (i32::from(x) - zp))
    })
}

/// Convolution: `input` `[in_c, in_h, in_w]`, `out` `[out_c, out_h, out_w]`,
/// `col` at least `in_c * kh * kw` bytes for one gathered patch.
pub(crate) fn conv2d(
    s: &Conv2dShape,
    lin: &QLinear<'_>,
    input: &[i8],
    col: &mut [i8],
    out: &mut [i8],
) -> Result<()> {
    let [oh, ow] = s.out_hw().ok_or(Error::SizeOverflow)?;
    let [kh, kw] = s.kernel;
    let k = s.in_c * kh * kw;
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

/// Dense layer with burn's `[in, out]` weight layout, 16 outputs at a time.
pub(crate) fn dense(lin: &QLinear<'_>, input: &[i8], outputs: usize, out: &mut [i8]) -> Result<()> {
    const BLOCK: usize = 16;
    let mut o0 = 0;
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
            })? = requant(a, lin, o0 + j)?;
        }
        o0 += n;
    }
    Ok(())
}

/// ReLU in place: real `max(x, 0)` is `max(q, zp)` on the same scale.
pub(crate) fn relu(x: &mut [i8], zp: i32) {
    let zp = zp.clamp(-128, 127) as i8;
    for v in x {
        *v = (*v).max(zp);
    }
}

/// Leaky ReLU in place, as TFLM's int8 kernel computes it.
pub(crate) fn leaky_relu(x: &mut [i8], in_zp: i32, out_zp: i32, identity: Requant, alpha: Requant) {
    for v in x {
        let d = i32::from(*v) - in_zp;
        let r = if d >= 0 { identity } else { alpha };
        let y = multiply_by_quantized_multiplier(d, r).saturating_add(out_zp);
        *v = y.clamp(-128, 127) as i8;
    }
}
