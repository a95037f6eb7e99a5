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

    /// The same convolution on its zero-padded input (`in_h + 2 ph` by
    /// `in_w + 2 pw`, no padding, the same output positions), if the sizes
    /// do not overflow.
    pub fn on_padded_input(&self) -> Option<Conv2dShape> {
        let [ph, pw] = self.padding;
        let s = Conv2dShape {
            in_h: self.in_h.checked_add(ph.checked_mul(2)?)?,
            in_w: self.in_w.checked_add(pw.checked_mul(2)?)?,
            padding: [0, 0],
            ..*self
        };
        s.in_c.checked_mul(s.in_h)?.checked_mul(s.in_w)?;
        (s.out_hw() == self.out_hw()).then_some(s)
    }

    /// Index of tap `t` (`(ic, ky, kx)` in weight order) from its patch's
    /// top-left value in an unpadded `in_c x in_h x in_w` input: the offset
    /// tables of the 32-bit ARM kernels.
    #[cfg(target_arch = "arm")]
    pub(crate) fn tap_index(&self, t: usize) -> usize {
        let [kh, kw] = self.kernel;
        let (c, r) = (t / (kh * kw).max(1), t % (kh * kw).max(1));
        c * self.in_h * self.in_w + (r / kw.max(1)) * self.in_w + r % kw.max(1)
    }
}

/// Writes each row of `input` (`shape`'s `in_c x in_h x in_w`) into its place
/// in `plane`, the zero-padded input of `shape.on_padded_input()`, through
/// `row(src, dst)`; the padding is left as it is (the caller's zeros).
pub(crate) fn fill_padded<T, U>(
    shape: &Conv2dShape,
    input: &[T],
    plane: &mut [U],
    mut row: impl FnMut(&[T], &mut [U]),
) -> Result<()> {
    let [ph, pw] = shape.padding;
    let grow = |len: usize, p: usize| p.checked_mul(2).and_then(|p2| len.checked_add(p2));
    let (Some(hp), Some(wp)) = (grow(shape.in_h, ph), grow(shape.in_w, pw)) else {
        return Err(Error::SizeOverflow);
    };
    let area = hp.checked_mul(wp).ok_or(Error::SizeOverflow)?;
    const SHORT: Error = Error::KernelLength {
        what: "conv2d padded input",
    };
    let plane_in = shape
        .in_h
        .checked_mul(shape.in_w)
        .ok_or(Error::SizeOverflow)?;
    let input_len = plane_in
        .checked_mul(shape.in_c)
        .ok_or(Error::SizeOverflow)?;
    if area == 0 || plane_in == 0 || input.len() < input_len {
        return Err(SHORT);
    }
    for (dst, src) in plane
        .chunks_exact_mut(area)
        .zip(input.chunks_exact(plane_in))
        .take(shape.in_c)
    {
        for (y, line) in src.chunks_exact(shape.in_w).enumerate() {
            let at = (y + ph) * wp + pw;
            row(line, dst.get_mut(at..at + shape.in_w).ok_or(SHORT)?);
        }
    }
    Ok(())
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
/// On 32-bit ARM the patches go through a table of tap offsets, and on
/// x86-64 above the portable level through 4 x 4 register transposes
/// ([`pack_inside`]); both need every receptive field inside the input, so
/// a padded layer whose zero-padded input fits [`PADDED`] floats is packed
/// from a zero-padded copy of its input ([`pack_padded`], written once per
/// call). Other layers, levels and targets go through [`pack_general`].
/// All put the same values in the same places.
fn pack_patches(shape: &Conv2dShape, input: &[f32], packed: &mut [[f32; NR]]) -> Result<()> {
    if cfg!(target_arch = "arm") || transposes() {
        if shape.padding == [0, 0] {
            return pack_inside(shape, input, packed);
        }
        if pack_padded(shape, input, packed)? {
            return Ok(());
        }
    }
    pack_general(shape, input, packed)
}

/// [`pack_patches`] from a zero-padded copy of the input, or `Ok(false)`
/// if it does not fit [`PADDED`] floats.
fn pack_padded(shape: &Conv2dShape, input: &[f32], packed: &mut [[f32; NR]]) -> Result<bool> {
    let Some((padded_shape, len)) = padded(shape) else {
        return Ok(false);
    };
    // Zeroed only at the size used; the zeros are the padding.
    let (mut small, mut large);
    let buf: &mut [f32] = if len <= SMALL_PADDED {
        small = [0f32; SMALL_PADDED];
        &mut small
    } else {
        large = [0f32; PADDED];
        &mut large
    };
    let buf = buf.get_mut(..len).ok_or(Error::SizeOverflow)?;
    fill_padded(shape, input, buf, |src, dst| dst.copy_from_slice(src))?;
    pack_inside(&padded_shape, buf, packed)?;
    Ok(true)
}

/// [`pack_patches`] for a layer without padding: on 32-bit ARM through a
/// table of the taps' offsets ([`taps::gather_lanes`](super::taps::gather_lanes))
/// where the patch fits [`TABLE`] taps and the positions fill whole panels,
/// on x86-64 above the portable level by register transposes, otherwise
/// [`pack_general`].
fn pack_inside(shape: &Conv2dShape, input: &[f32], packed: &mut [[f32; NR]]) -> Result<()> {
    #[cfg(target_arch = "arm")]
    if pack_table(shape, input, packed)? {
        return Ok(());
    }
    #[cfg(target_arch = "x86_64")]
    if transposes() {
        let (Some([_, ow]), Some(positions)) = (shape.out_hw(), shape.positions()) else {
            return Err(Error::SizeOverflow);
        };
        let plane = shape
            .in_h
            .checked_mul(shape.in_w)
            .ok_or(Error::SizeOverflow)?;
        let done = {
            super::im2col_x86::pack(
                input,
                shape.in_c,
                plane,
                shape.in_w,
                shape.kernel,
                shape.stride,
                ow,
                positions,
                packed,
            )
        };
        if done {
            return Ok(());
        }
    }
    pack_general(shape, input, packed)
}

/// Whether patches are packed by register transposes
/// ([`super::im2col_x86::pack`]): on x86-64 at
/// [`crate::simd::Level::Avx2Fma`] and above (the portable level keeps
/// plain loops).
fn transposes() -> bool {
    cfg!(target_arch = "x86_64") && crate::simd::avx2(crate::simd::active())
}

/// Taps of [`pack_table`]'s offset table (1,152 bytes of stack).
#[cfg(target_arch = "arm")]
const TABLE: usize = 288;

/// [`pack_inside`] through a tap table, or `Ok(false)` for a layer it does
/// not take (see there).
#[cfg(target_arch = "arm")]
fn pack_table(shape: &Conv2dShape, input: &[f32], packed: &mut [[f32; NR]]) -> Result<bool> {
    use super::taps::{Taps, gather_lanes};
    let (Some([_, ow]), Some(k), Some(positions)) =
        (shape.out_hw(), shape.patch_len(), shape.positions())
    else {
        return Err(Error::SizeOverflow);
    };
    let input_len = shape
        .in_h
        .checked_mul(shape.in_w)
        .and_then(|a| a.checked_mul(shape.in_c))
        .ok_or(Error::SizeOverflow)?;
    if k == 0 || k > TABLE || !positions.is_multiple_of(NR) || shape.padding != [0, 0] {
        return Ok(false);
    }
    let input = input.get(..input_len).ok_or(Error::KernelLength {
        what: "conv2d input",
    })?;
    let mut table = [0u32; TABLE];
    let offsets = table.get_mut(..k).ok_or(Error::SizeOverflow)?;
    for (t, o) in offsets.iter_mut().enumerate() {
        *o = u32::try_from(4 * shape.tap_index(t)).map_err(|_| Error::SizeOverflow)?;
    }
    let Some(taps) = Taps::new(offsets, 4) else {
        return Ok(false);
    };
    let [sh, sw] = shape.stride;
    let panels = packed
        .get_mut(..positions / NR * k)
        .ok_or(Error::KernelLength {
            what: "conv2d packed patch",
        })?;
    for (q, panel) in panels.chunks_exact_mut(k).enumerate() {
        let bases: [usize; NR] = core::array::from_fn(|j| {
            let p = q * NR + j;
            (p / ow) * sh * shape.in_w + (p % ow) * sw
        });
        if !gather_lanes(input, bases, &taps, panel) {
            return Err(Error::KernelLength {
                what: "conv2d input row",
            });
        }
    }
    Ok(true)
}

/// Floats of [`pack_patches`]'s larger padded-input buffer (8 KiB of
/// stack): the Treasure Hunt networks' second layer (8 x 14 x 14) and
/// MNIST-sized inputs fit.
const PADDED: usize = 2048;

/// The smaller buffer (4 KiB; a 1 x 26 x 26 first layer), zeroed instead of
/// the larger where it is enough.
const SMALL_PADDED: usize = 1024;

/// `shape` on its zero-padded input and that input's length, if it fits
/// [`PADDED`].
fn padded(shape: &Conv2dShape) -> Option<(Conv2dShape, usize)> {
    let s = shape.on_padded_input()?;
    let len = s.in_c * s.in_h * s.in_w;
    (len <= PADDED).then_some((s, len))
}

/// [`pack_patches`] on the input as it is: lanes whose receptive field lies
/// inside the input (all of them without padding) copy each kernel row as
/// one contiguous run; only lanes on a padded border test every tap.
fn pack_general(shape: &Conv2dShape, input: &[f32], packed: &mut [[f32; NR]]) -> Result<()> {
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
    extern crate std;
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

    /// A seeded xorshift32 stream, for the random layers of the packing tests.
    fn xorshift(mut seed: u32) -> impl FnMut() -> u32 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed
        }
    }

    /// The bits of packed panels, for exact comparisons.
    fn bits(p: &[[f32; NR]]) -> std::vec::Vec<u32> {
        p.iter().flatten().map(|v| v.to_bits()).collect()
    }

    /// Packing from the zero-padded copy (and, on 32-bit ARM, through the
    /// tap table; on x86-64 at AVX2, by register transposes) puts the same
    /// bits in the same panels as the general packing, on padded layers
    /// that fit the buffer and (through the general path) on ones that do
    /// not.
    #[test]
    fn the_padded_copy_packs_what_the_general_path_packs() {
        use std::vec;
        let mut next = xorshift(7);
        let (mut fitted, mut tabled) = (0, 0);
        for case in 0..300 {
            let k = 1 + (next() % 5) as usize;
            let shape = Conv2dShape {
                in_c: 1 + (next() % 9) as usize,
                in_h: 1 + (next() % 30) as usize,
                in_w: 1 + (next() % 30) as usize,
                out_c: 1,
                kernel: [k, 1 + (next() % 5) as usize],
                stride: [1 + (next() % 3) as usize, 1 + (next() % 3) as usize],
                padding: [(next() % 4) as usize, (next() % 4) as usize],
            };
            let (Some(n), Some(kk)) = (shape.positions(), shape.patch_len()) else {
                continue;
            };
            let fits = padded(&shape).is_some();
            fitted += usize::from(shape.padding != [0, 0] && fits);
            // The conditions under which 32-bit ARM packs through the tap
            // table (`pack_table`), on the input or its padded copy.
            let inside = shape.padding == [0, 0] || fits;
            tabled += usize::from(inside && n % NR == 0 && kk <= 288);
            let x: std::vec::Vec<f32> = (0..shape.in_c * shape.in_h * shape.in_w)
                .map(|_| next() as f32 / 7.0 - 3e8)
                .collect();
            let panels = n.div_ceil(NR) * kk;
            let mut want = vec![[f32::NAN; NR]; panels];
            let mut got = vec![[f32::NAN; NR]; panels];
            pack_general(&shape, &x, &mut want).unwrap();
            pack_patches(&shape, &x, &mut got).unwrap();
            assert_eq!(bits(&got), bits(&want), "case {case}: {shape:?}");
            // The padded copy on every target, where it takes the layer.
            let mut got = vec![[f32::NAN; NR]; panels];
            if pack_padded(&shape, &x, &mut got).unwrap() {
                assert_eq!(
                    bits(&got),
                    bits(&want),
                    "case {case}, padded copy: {shape:?}"
                );
            }
        }
        assert!(fitted > 50, "only {fitted} cases took the padded copy");
        assert!(tabled > 20, "only {tabled} cases fit the tap table");
    }

    /// The register-transpose packing of x86-64 writes the general
    /// packing's bits on every layer without padding it takes, and takes
    /// every such layer (kernel widths 1-9 cover a partial last group of
    /// four taps; positions not a multiple of 16 leave dead lanes).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_transposed_packing_packs_what_the_general_path_packs() {
        use std::vec;
        let mut next = xorshift(11);
        let mut taken = 0;
        for case in 0..300 {
            let shape = Conv2dShape {
                in_c: 1 + (next() % 6) as usize,
                in_h: 1 + (next() % 30) as usize,
                in_w: 1 + (next() % 30) as usize,
                out_c: 1,
                kernel: [1 + (next() % 5) as usize, 1 + (next() % 9) as usize],
                stride: [1 + (next() % 4) as usize, 1 + (next() % 4) as usize],
                padding: [0, 0],
            };
            let (Some([_, ow]), Some(n), Some(kk)) =
                (shape.out_hw(), shape.positions(), shape.patch_len())
            else {
                continue;
            };
            let x: vec::Vec<f32> = (0..shape.in_c * shape.in_h * shape.in_w)
                .map(|_| next() as f32 / 7.0 - 3e8)
                .collect();
            let panels = n.div_ceil(NR) * kk;
            let mut want = vec![[f32::NAN; NR]; panels];
            let mut got = vec![[f32::NAN; NR]; panels];
            pack_general(&shape, &x, &mut want).unwrap();
            let plane = shape.in_h * shape.in_w;
            let took = super::super::im2col_x86::pack(
                &x,
                shape.in_c,
                plane,
                shape.in_w,
                shape.kernel,
                shape.stride,
                ow,
                n,
                &mut got,
            );
            assert!(took, "case {case}: {shape:?} not taken");
            assert_eq!(bits(&got), bits(&want), "case {case}: {shape:?}");
            // One value short of the input is refused, not read past.
            assert!(!super::super::im2col_x86::pack(
                &x[..x.len() - 1],
                shape.in_c,
                plane,
                shape.in_w,
                shape.kernel,
                shape.stride,
                ow,
                n,
                &mut got,
            ));
            taken += 1;
        }
        assert!(taken > 100, "only {taken} layers had an output");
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
