//! int8 2-D convolution (cross-correlation, as burn's `Conv2d`), one output
//! position at a time: gather the patch, then one dot product per channel.

use super::requant::requant;
use crate::error::{Error, Result};
use crate::kernels::conv2d::Conv2dShape;
use crate::quant::linear::QLinear;

/// `sum_i w[i] * (x[i] - zp)` with TFLM's wrapping int32 accumulator.
fn dot(w: &[u8], x: &[i8], zp: i32) -> i32 {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quant::kernels::testing::{Fixture, Int8s, oracle};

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
        conv2d(&s, &f.lin(), x, &mut col, &mut got[..n]).unwrap();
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
        conv2d(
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
        conv2d(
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
        let e = conv2d(&s, &f.lin(), &x, &mut col, &mut out).unwrap_err();
        assert_eq!(
            e,
            Error::KernelLength {
                what: "int8 conv2d weight"
            }
        );
        let f = Fixture::new(&[1, 0, 0, 1], &[0], &[1.0], 0, 0);
        let e = conv2d(&s, &f.lin(), &x, &mut col[..3], &mut out).unwrap_err();
        assert_eq!(
            e,
            Error::KernelLength {
                what: "int8 conv2d patch buffer"
            }
        );
        let e = conv2d(&s, &f.lin(), &x[..8], &mut col, &mut out).unwrap_err();
        assert_eq!(
            e,
            Error::KernelLength {
                what: "int8 conv2d input"
            }
        );
        let e = conv2d(&s, &f.lin(), &x, &mut col, &mut out[..3]).unwrap_err();
        assert_eq!(
            e,
            Error::KernelLength {
                what: "int8 conv2d output"
            }
        );
    }
}
