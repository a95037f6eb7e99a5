//! 2-D convolution (cross-correlation, as burn's `Conv2d`) by packing input
//! patches (im2col) into panels and one matrix product with the weights.

use super::gemm::{self, NR};
use crate::blob::F32Le;
use crate::error::{Error, Result};

/// Geometry of one convolution, all sizes in elements. Built and checked once
/// at load time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Conv2dShape {
    /// Input channels.
    pub in_c: usize,
    /// Input height.
    pub in_h: usize,
    /// Input width.
    pub in_w: usize,
    /// Output channels.
    pub out_c: usize,
    /// Kernel height and width.
    pub kernel: [usize; 2],
    /// Vertical and horizontal stride.
    pub stride: [usize; 2],
    /// Vertical and horizontal zero padding.
    pub padding: [usize; 2],
}

impl Conv2dShape {
    /// Output height and width, `None` if the kernel does not fit the padded
    /// input or the stride is zero.
    pub fn out_hw(&self) -> Option<[usize; 2]> {
        let axis = |len: usize, k: usize, s: usize, p: usize| -> Option<usize> {
            let padded = len.checked_add(p.checked_mul(2)?)?;
            if s == 0 || k == 0 || padded < k {
                return None;
            }
            Some((padded - k) / s + 1)
        };
        Some([
            axis(self.in_h, self.kernel[0], self.stride[0], self.padding[0])?,
            axis(self.in_w, self.kernel[1], self.stride[1], self.padding[1])?,
        ])
    }

    /// Elements in one input patch: `in_c * kh * kw`.
    pub fn patch_len(&self) -> Option<usize> {
        self.in_c
            .checked_mul(self.kernel[0])?
            .checked_mul(self.kernel[1])
    }

    /// Output positions: `out_h * out_w`.
    pub fn positions(&self) -> Option<usize> {
        let [h, w] = self.out_hw()?;
        h.checked_mul(w)
    }

    /// f32 elements of packed-patch scratch this convolution needs.
    pub fn col_len(&self) -> Option<usize> {
        gemm::packed_rows(self.patch_len()?, self.positions()?)?.checked_mul(NR)
    }

    /// Multiply-accumulates of one forward pass.
    pub fn macs(&self) -> Option<usize> {
        self.patch_len()?
            .checked_mul(self.positions()?)?
            .checked_mul(self.out_c)
    }
}

/// Run the convolution: `input` is `in_c x in_h x in_w`, `out` receives
/// `out_c x out_h x out_w`; `weight` is burn's `[out_c, in_c, kh, kw]` and
/// `col` is scratch of at least [`Conv2dShape::col_len`] elements.
pub fn forward(
    shape: &Conv2dShape,
    input: &[f32],
    weight: F32Le<'_>,
    bias: F32Le<'_>,
    col: &mut [f32],
    out: &mut [f32],
) -> Result<()> {
    let k = shape.patch_len().ok_or(Error::SizeOverflow)?;
    let n = shape.positions().ok_or(Error::SizeOverflow)?;
    let needed = shape.col_len().ok_or(Error::SizeOverflow)?;
    let found = col.len();
    let (packed, _) = col
        .get_mut(..needed)
        .ok_or(Error::ScratchTooSmall { needed, found })?
        .as_chunks_mut::<NR>();
    pack_patches(shape, input, packed)?;
    gemm::gemm_bias(weight, bias, shape.out_c, k, packed, n, out)
}

/// im2col into panels: panel `q`, row `(ic, ky, kx)`, lane `j` holds the input
/// pixel under kernel tap `(ky, kx)` of channel `ic` for output position
/// `q * NR + j` (zero for padding and for lanes past the last position).
///
/// Lanes whose receptive field lies inside the input (all of them without
/// padding) copy each kernel row as one contiguous run; only lanes on a padded
/// border test every tap.
fn pack_patches(shape: &Conv2dShape, input: &[f32], packed: &mut [[f32; NR]]) -> Result<()> {
    let [out_h, out_w] = shape.out_hw().ok_or(Error::SizeOverflow)?;
    let k = shape.patch_len().ok_or(Error::SizeOverflow)?;
    // Checked here, once: every index below is bounded by these products.
    let positions = out_h.checked_mul(out_w).ok_or(Error::SizeOverflow)?;
    let plane = shape
        .in_h
        .checked_mul(shape.in_w)
        .ok_or(Error::SizeOverflow)?;
    let input_len = plane.checked_mul(shape.in_c).ok_or(Error::SizeOverflow)?;
    isize::try_from(input_len).map_err(|_| Error::SizeOverflow)?;
    let (h, w) = (shape.in_h as isize, shape.in_w as isize);
    let [kh, kw] = shape.kernel;
    let [sh, sw] = shape.stride;
    let [ph, pw] = shape.padding;
    let input = input.get(..input_len).ok_or(Error::KernelLength {
        what: "conv2d input",
    })?;
    for (q, panel) in packed.chunks_exact_mut(k.max(1)).enumerate() {
        // Per lane: top-left input coordinate of its receptive field, and
        // whether it is a real position whose field lies inside the input.
        let mut y0 = [0isize; NR];
        let mut x0 = [0isize; NR];
        let mut live = [false; NR];
        let mut inside = [false; NR];
        for j in 0..NR {
            let p = q * NR + j;
            if p < positions {
                y0[j] = ((p / out_w) * sh) as isize - ph as isize;
                x0[j] = ((p % out_w) * sw) as isize - pw as isize;
                live[j] = true;
                inside[j] = y0[j] >= 0
                    && x0[j] >= 0
                    && y0[j] + kh as isize <= h
                    && x0[j] + kw as isize <= w;
            }
        }
        // One kernel row (kw panel rows, a few hundred bytes) at a time, all
        // lanes, so the writes stay in L1.
        let mut rows = panel.chunks_exact_mut(kw.max(1));
        for channel in input.chunks_exact(plane) {
            for ky in 0..kh as isize {
                let Some(taps) = rows.next() else {
                    return Err(Error::KernelLength {
                        what: "conv2d packed patch",
                    });
                };
                for j in 0..NR {
                    let iy = y0[j] + ky;
                    if inside[j] {
                        let start = (iy * w + x0[j]) as usize;
                        let src = channel.get(start..start + kw).ok_or(Error::KernelLength {
                            what: "conv2d input row",
                        })?;
                        for (row, &v) in taps.iter_mut().zip(src) {
                            row[j] = v;
                        }
                    } else {
                        for (kx, row) in taps.iter_mut().enumerate() {
                            let ix = x0[j] + kx as isize;
                            row[j] = if live[j] && iy >= 0 && iy < h && ix >= 0 && ix < w {
                                channel.get((iy * w + ix) as usize).copied().unwrap_or(0.0)
                            } else {
                                0.0
                            };
                        }
                    }
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn le<const N: usize>(v: &[f32]) -> [u8; N] {
        let mut b = [0u8; N];
        for (c, x) in b.chunks_exact_mut(4).zip(v) {
            c.copy_from_slice(&x.to_le_bytes());
        }
        b
    }

    #[test]
    fn one_channel_3x3_input_2x2_kernel_by_hand() {
        // x = [[1,2,3],[4,5,6],[7,8,9]], w = [[1,0],[0,-1]], b = 0.5, stride 1:
        // y = [[1-5, 2-6], [4-8, 5-9]] + 0.5 = [[-3.5, -3.5], [-3.5, -3.5]]
        let shape = Conv2dShape {
            in_c: 1,
            in_h: 3,
            in_w: 3,
            out_c: 1,
            kernel: [2, 2],
            stride: [1, 1],
            padding: [0, 0],
        };
        let x = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
        let w: [u8; 16] = le(&[1.0, 0.0, 0.0, -1.0]);
        let b: [u8; 4] = le(&[0.5]);
        let mut col = [0.0; 64];
        let mut out = [0.0; 4];
        forward(
            &shape,
            &x,
            F32Le::new(&w),
            F32Le::new(&b),
            &mut col,
            &mut out,
        )
        .unwrap();
        assert_eq!(out, [-3.5; 4]);
    }

    #[test]
    fn padding_and_stride_by_hand() {
        // x = [[1,2],[3,4]], 3x3 kernel of ones, padding 1, stride 2 -> 1x1 output
        // at the top-left: sum of the window centred on x[0][0] = 1+2+3+4 = 10.
        // Two output channels: the second kernel is the centre tap only -> x[0][0] = 1.
        let shape = Conv2dShape {
            in_c: 1,
            in_h: 2,
            in_w: 2,
            out_c: 2,
            kernel: [3, 3],
            stride: [2, 2],
            padding: [1, 1],
        };
        assert_eq!(shape.out_hw(), Some([1, 1]));
        let mut wv = [1.0f32; 18];
        for (i, v) in wv[9..].iter_mut().enumerate() {
            *v = if i == 4 { 1.0 } else { 0.0 };
        }
        let w: [u8; 72] = le(&wv);
        let b: [u8; 8] = le(&[0.0, -0.25]);
        let mut col = [0.0; 9 * NR];
        let mut out = [0.0; 2];
        forward(
            &shape,
            &[1.0, 2.0, 3.0, 4.0],
            F32Le::new(&w),
            F32Le::new(&b),
            &mut col,
            &mut out,
        )
        .unwrap();
        assert_eq!(out, [10.0, 0.75]);
    }

    #[test]
    fn two_input_channels_sum() {
        // Two 1x1 channels [2] and [3], 1x1 kernel with weights [10, 100] -> 320.
        let shape = Conv2dShape {
            in_c: 2,
            in_h: 1,
            in_w: 1,
            out_c: 1,
            kernel: [1, 1],
            stride: [1, 1],
            padding: [0, 0],
        };
        let w: [u8; 8] = le(&[10.0, 100.0]);
        let b: [u8; 4] = le(&[0.0]);
        let mut col = [0.0; 2 * NR];
        let mut out = [0.0; 1];
        forward(
            &shape,
            &[2.0, 3.0],
            F32Le::new(&w),
            F32Le::new(&b),
            &mut col,
            &mut out,
        )
        .unwrap();
        assert_eq!(out, [320.0]);
    }

    #[test]
    fn kernel_larger_than_padded_input_has_no_output_shape() {
        let shape = Conv2dShape {
            in_c: 1,
            in_h: 2,
            in_w: 2,
            out_c: 1,
            kernel: [5, 5],
            stride: [1, 1],
            padding: [1, 1],
        };
        assert_eq!(shape.out_hw(), None);
    }

    #[test]
    fn short_scratch_is_an_error() {
        let shape = Conv2dShape {
            in_c: 1,
            in_h: 3,
            in_w: 3,
            out_c: 1,
            kernel: [2, 2],
            stride: [1, 1],
            padding: [0, 0],
        };
        let w: [u8; 16] = le(&[1.0; 4]);
        let b: [u8; 4] = le(&[0.0]);
        let mut col = [0.0; 8];
        let mut out = [0.0; 4];
        let r = forward(
            &shape,
            &[0.0; 9],
            F32Le::new(&w),
            F32Le::new(&b),
            &mut col,
            &mut out,
        );
        assert!(matches!(r, Err(Error::ScratchTooSmall { .. })));
    }
}
