//! The int8 convolution on ARMv7E-M DSP instructions (the `dsp` feature on
//! an `arm` target: what the Cortex-M4 firmware runs), bit for bit the
//! scalar kernel's outputs.
//!
//! Each output position's patch is laid out once as int16 pairs of `x - zp`
//! in `SXTB16`'s lane order ([`super::arm::expand`]'s layout), rounded up to
//! whole groups of four taps; the weight rows are used as they are when the
//! patch length `k` is a multiple of four, or copied once per call with
//! zero taps up to the next multiple (so the last group needs no tap-by-tap
//! tail: a zero weight adds nothing whatever the patch holds there). Four
//! positions at a time are dotted with each channel's row
//! ([`arm::dot_four_rows`]), the rest one position and two channels at a time
//! ([`arm::dot_pair`]); the sums of up to [`POSITIONS`] positions are then
//! requantised a channel at a time ([`Prepared`]: the scalar
//! requantisation's bits).
//!
//! Where the patch comes from:
//! - [`Source::Plane`], when the zero-padded input fits [`PLANE`]
//!   halfwords: the whole input minus its zero point, padded with zeros
//!   (padding taps read the zero point, real zero), is written once per call
//!   as int16, and a patch is [`arm::gather_table`]'s copy through a table of
//!   the taps' offsets (2.75 instructions per tap). The table is the same
//!   for every position, only its base moves.
//! - [`Source::Gather`], otherwise: the patch is gathered as bytes
//!   ([`gather`]) and expanded per position.

use super::activation::Fused;
use super::arm;
use super::patch::{Checked, OUTPUT, PATCH, checked, gather};
use super::requant::Prepared;
use super::stack_buf::StackBuf;
use crate::error::{Error, Result};
use crate::kernels::conv2d::Conv2dShape;
use crate::quant::linear::QLinear;

/// Patch bytes the DSP path expands on the stack (to int16 pairs: 2 KiB);
/// a longer patch runs the scalar kernel.
const PATCH_TAPS: usize = 1024;

/// Output channels whose output stages the DSP path prepares at once (even).
const GROUP: usize = 16;

/// Output positions whose sums the DSP path keeps (with [`GROUP`]: 1 KiB of
/// stack) before requantising them a channel at a time.
const POSITIONS: usize = 16;

/// Halfwords of the zero-padded int16 input [`Source::Plane`] writes on the
/// stack (6 KiB; a layer zeroes only the part it uses): enough for the
/// Treasure Hunt networks' layers (8 x 14 x 14 padded) and the novelty
/// demo's (16 x 13 x 13).
const PLANE: usize = 3072;

/// Groups of four taps of the four positions' patches the DSP path keeps
/// ([`arm::QuadGroup`], 2 KiB of stack): patches of at most 256 whole taps
/// (the novelty demo's 16-channel 4 x 4 patches) go four positions at a
/// time, longer ones one position at a time.
const QUAD_GROUPS: usize = 64;

/// Taps of [`Source::Plane`]'s offset table (1 KiB of stack): one quad's;
/// a longer patch gathers.
const TABLE: usize = 4 * QUAD_GROUPS;

/// Weight bytes of rows padded to whole groups of four taps that the DSP
/// path copies on the stack; a layer with more (and `k mod 4 != 0`) runs
/// the scalar kernel.
const PADDED_WEIGHTS: usize = 1024;

/// Where the DSP path's patches come from (see the module doc).
enum Source<'a> {
    /// The zero-padded input as int16 `x - zp`, `[in_c, in_h + 2 ph, in_w +
    /// 2 pw]`, with the byte offset of each expanded halfword's tap from the
    /// patch's top-left corner, and the padded row length.
    Plane {
        plane: &'a [i16],
        taps: arm::Taps<'a>,
        row: usize,
    },
    /// Gather the patch as bytes into `col`, then expand it.
    Gather { x: &'a [i8], pad: i8, zp: i32 },
}

impl Source<'_> {
    /// Position `[oy, ox]`'s patch into slot `i < 4` of `quad` (see
    /// [`arm::QuadGroup`]), `k4 / 4` groups; the byte gather expands it into
    /// `one` (at least `k4 / 2` words) first.
    fn fill_quad(
        &self,
        s: &Conv2dShape,
        pos: [usize; 2],
        k: usize,
        col: &mut [i8],
        (quad, i): (&mut [arm::QuadGroup], usize),
        one: &mut [u32],
    ) -> Result<()> {
        let groups = k.div_ceil(4);
        if i >= 4 {
            return Err(PATCH);
        }
        match *self {
            Source::Plane { plane, taps, row } => {
                let base = pos[0] * s.stride[0] * row + pos[1] * s.stride[1];
                let out = quad.as_flattened_mut().get_mut(2 * i..).ok_or(PATCH)?;
                arm::gather_table::<8>(plane.get(base..).ok_or(PATCH)?, &taps, out)
                    .then_some(())
                    .ok_or(PATCH)
            }
            Source::Gather { .. } => {
                let one = one.get_mut(..2 * groups).ok_or(PATCH)?;
                self.fill(s, pos, k, col, one)?;
                for (g, w) in quad.iter_mut().zip(one.as_chunks::<2>().0) {
                    g.get_mut(2 * i..2 * i + 2).ok_or(PATCH)?.copy_from_slice(w);
                }
                Ok(())
            }
        }
    }

    /// Position `[oy, ox]`'s patch into `xq`: `k4 / 2` words in `SXTB16`'s
    /// lane order; taps `k..k4` hold values that meet zero weights.
    fn fill(
        &self,
        s: &Conv2dShape,
        [oy, ox]: [usize; 2],
        k: usize,
        col: &mut [i8],
        xq: &mut [u32],
    ) -> Result<()> {
        match *self {
            Source::Plane { plane, taps, row } => {
                let base = oy * s.stride[0] * row + ox * s.stride[1];
                arm::gather_table::<2>(plane.get(base..).ok_or(PATCH)?, &taps, xq)
                    .then_some(())
                    .ok_or(PATCH)
            }
            Source::Gather { x, pad, zp } => {
                let patch = col.get_mut(..k).ok_or(PATCH)?;
                gather(s, x, [oy, ox], pad, patch)?;
                let whole = k - k % 4;
                arm::expand(patch, zp, xq);
                if whole < k {
                    let mut last = [pad; 4];
                    for (t, &v) in last.iter_mut().zip(patch.get(whole..).unwrap_or(&[])) {
                        *t = v;
                    }
                    let words = xq.get_mut(whole / 2..whole / 2 + 2).ok_or(PATCH)?;
                    arm::expand(&last, zp, words);
                }
                Ok(())
            }
        }
    }
}

/// The convolution on SXTB16 / SMLAD (see the module doc), the fused
/// activation `act` applied to every output as it is written, or `Ok(false)` without
/// writing anything for a layer it does not take (a patch longer than
/// [`PATCH_TAPS`], a zero point outside int8, or too many weights to pad),
/// which the caller runs on the other kernels.
pub(super) fn conv2d_dsp(
    s: &Conv2dShape,
    lin: &QLinear<'_>,
    input: &[i8],
    col: &mut [i8],
    out: &mut [i8],
    act: Fused<'_>,
) -> Result<bool> {
    let Checked {
        ow,
        k,
        plane: positions,
        x,
        weight,
        outputs,
    } = checked(s, lin, input, col.len(), out.len())?;
    let zp = lin.in_zp;
    let k4 = k.div_ceil(4) * 4;
    if k == 0 || k4 > PATCH_TAPS || positions == 0 || !(-128..=127).contains(&zp) {
        return Ok(false);
    }
    // Rows of `kr` bytes, zero taps from `k` on. (Every buffer is zeroed
    // only as far as this layer uses it, `StackBuf`.)
    let mut padded_buf = StackBuf::<u8, PADDED_WEIGHTS>::new();
    let (rows, kr) = if k == k4 {
        (weight, k)
    } else {
        let Some(padded) = s.out_c.checked_mul(k4).and_then(|n| padded_buf.zeroed(n)) else {
            return Ok(false);
        };
        for (d, w) in padded.chunks_exact_mut(k4).zip(weight.chunks_exact(k)) {
            d.get_mut(..k).ok_or(PATCH)?.copy_from_slice(w);
        }
        (&*padded, k4)
    };
    let (mut plane_buf, mut table_buf) =
        (StackBuf::<i16, PLANE>::new(), StackBuf::<u32, TABLE>::new());
    // (A patch longer than the table gathers: no plane to zero for it.)
    let plane = plane_len(s)
        .filter(|_| k4 <= TABLE)
        .and_then(|n| plane_buf.zeroed(n))
        .unwrap_or(&mut []);
    let table = table_buf.zeroed(k4).unwrap_or(&mut []);
    let source = match planar(s, x, zp, k, plane, table)? {
        Some((plane, taps, row)) => Source::Plane { plane, taps, row },
        None => Source::Gather {
            x,
            pad: zp as i8,
            zp,
        },
    };
    let out = out.get_mut(..outputs).ok_or(OUTPUT)?;
    let groups = k4 / 4;
    let words = k4 / 2;
    // Four positions' patches where they fit a quad, and one position's
    // (the positions left over, and every position of a longer patch).
    let mut one_buf = StackBuf::<u32, { PATCH_TAPS / 2 }>::new();
    let mut quad_buf = StackBuf::<arm::QuadGroup, QUAD_GROUPS>::new();
    let one = one_buf.zeroed(words).ok_or(PATCH)?;
    let mut quad = quad_buf.zeroed(groups);
    let bound = super::requant::sum_bound(k);
    let mut stages = [Prepared::ZERO; GROUP];
    let mut biases = [0i32; GROUP];
    // sums[c * POSITIONS + j]: channel `c0 + c`, position `p0 + j`.
    let mut sums_buf = StackBuf::<i32, { GROUP * POSITIONS }>::new();
    // (Whole pairs of channels: an odd last one takes the next pair's slot.)
    let sum_channels = GROUP.min(s.out_c).next_multiple_of(2);
    let sums = sums_buf.zeroed(sum_channels * POSITIONS).ok_or(BIAS)?;
    let mut c0 = 0;
    while c0 < s.out_c {
        let n = GROUP.min(s.out_c - c0);
        let rows = rows.get(c0 * kr..(c0 + n) * kr).ok_or(WEIGHT)?;
        for (j, (st, b)) in stages.iter_mut().zip(biases.iter_mut()).take(n).enumerate() {
            *st = Prepared::new(lin, c0 + j, bound)?;
            *b = lin.bias.get(c0 + j).ok_or(BIAS)?;
        }
        let (stages, biases) = (stages.get(..n).ok_or(BIAS)?, biases.get(..n).ok_or(BIAS)?);
        let outs = out
            .get_mut(c0 * positions..(c0 + n) * positions)
            .ok_or(OUTPUT)?;
        let mut p0 = 0;
        while p0 < positions {
            let m = POSITIONS.min(positions - p0);
            let mut j = 0;
            while let Some(quad) = quad.as_deref_mut()
                && j + 4 <= m
            {
                for i in 0..4 {
                    let p = p0 + j + i;
                    source.fill_quad(s, [p / ow, p % ow], k, col, (quad, i), one)?;
                }
                let dst = sums.get_mut(j..).ok_or(BIAS)?;
                if !arm::dot_four_rows::<POSITIONS>(rows, n, quad, dst) {
                    return Err(PATCH);
                }
                j += 4;
            }
            for j in j..m {
                let p = p0 + j;
                let xq = one.get_mut(..words).ok_or(PATCH)?;
                source.fill(s, [p / ow, p % ow], k, col, xq)?;
                let xq = &*xq;
                let mut pairs = rows.chunks_exact(2 * kr);
                let mut accs = sums.chunks_exact_mut(2 * POSITIONS);
                for (two, a) in pairs.by_ref().zip(accs.by_ref()) {
                    let (r0, r1) = two.split_at(kr);
                    let (d0, d1) = arm::dot_pair(r0, r1, xq);
                    let (a0, a1) = a.split_at_mut(POSITIONS);
                    *a0.get_mut(j).ok_or(BIAS)? = d0;
                    *a1.get_mut(j).ok_or(BIAS)? = d1;
                }
                if let (Some(row), Some(a)) = (pairs.remainder().get(..kr), accs.next()) {
                    *a.get_mut(j).ok_or(BIAS)? = arm::dot(row, xq);
                }
            }
            // One channel at a time over the block's positions, so that its
            // stage stays in registers and its outputs are contiguous.
            for (((st, &b), dst), acc) in stages
                .iter()
                .zip(biases)
                .zip(outs.chunks_exact_mut(positions))
                .zip(sums.chunks_exact(POSITIONS))
            {
                st.apply_all(
                    b,
                    acc.get(..m).ok_or(BIAS)?,
                    dst.get_mut(p0..).ok_or(OUTPUT)?,
                    act,
                );
            }
            p0 += m;
        }
        c0 += n;
    }
    Ok(true)
}

/// Halfwords of `s`'s zero-padded input, `in_c (in_h + 2 ph) (in_w + 2
/// pw)`, if that does not overflow.
fn plane_len(s: &Conv2dShape) -> Option<usize> {
    let p = s.on_padded_input()?;
    Some(p.in_c * p.in_h * p.in_w)
}

/// [`Source::Plane`]'s buffers for `s`: the zero-padded int16 input `x -
/// zp` in `plane` (which must hold zeros) and the offset table in `table`
/// (`k` rounded up to four entries), returned with the padded row length;
/// `None` when they do not fit.
fn planar<'p, 't>(
    s: &Conv2dShape,
    x: &[i8],
    zp: i32,
    k: usize,
    plane: &'p mut [i16],
    table: &'t mut [u32],
) -> Result<Option<(&'p [i16], arm::Taps<'t>, usize)>> {
    let k4 = k.div_ceil(4) * 4;
    let (Some(padded), Some(len)) = (s.on_padded_input(), plane_len(s)) else {
        return Ok(None);
    };
    let (Some(plane), Some(table)) = (plane.get_mut(..len), table.get_mut(..k4)) else {
        return Ok(None);
    };
    if len > (u32::MAX / 2) as usize {
        return Ok(None);
    }
    // `plane` is fresh zeros: the padding is written by not writing it.
    crate::kernels::conv2d::fill_padded(s, x, plane, |src, dst| arm::widen(src, zp, dst))?;
    // Halfword h of an expanded group of four holds tap [0, 2, 1, 3][h % 4]
    // of the group (`arm::expand`'s lane order).
    for (h, t) in table.iter_mut().enumerate() {
        let tap = (h & !3) | [0, 2, 1, 3][h & 3];
        *t = if tap < k {
            (2 * padded.tap_index(tap)) as u32
        } else {
            0
        };
    }
    Ok(arm::Taps::new(table, 2).map(|taps| (&*plane, taps, padded.in_w)))
}

const WEIGHT: Error = Error::KernelLength {
    what: "int8 conv2d weight",
};
const BIAS: Error = Error::KernelLength {
    what: "int8 conv2d bias",
};

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::quant::fixed::quantize_multiplier;
    use crate::quant::kernels::activation::{LeakyTable, relu};
    use crate::quant::kernels::conv2d::conv2d;
    use crate::quant::kernels::testing::{Fixture, Int8s};
    use std::vec;

    fn shape(in_c: usize, hw: usize, out_c: usize, k: usize, s: usize, p: usize) -> Conv2dShape {
        Conv2dShape {
            in_c,
            in_h: hw,
            in_w: hw,
            out_c,
            kernel: [k, k],
            stride: [s, s],
            padding: [p, p],
        }
    }

    /// `conv2d_dsp` on random tensors: whether it took the layer, and if so
    /// that its outputs are the scalar kernel's, then ReLU's with a floor,
    /// then a leaky ReLU's through its table.
    fn against_scalar(s: Conv2dShape, in_zp: i32, out_zp: i32, seed: u32) -> bool {
        let mut g = Int8s::new(seed);
        let k = s.patch_len().unwrap();
        let weights: std::vec::Vec<i8> = (0..s.out_c * k).map(|_| g.weight()).collect();
        let bias: std::vec::Vec<i32> = (0..s.out_c).map(|c| (c as i32 - 3) * 977).collect();
        let scales: std::vec::Vec<f64> = (0..s.out_c).map(|c| 0.002 * (1.0 + c as f64)).collect();
        let f = Fixture::new(&weights, &bias, &scales, in_zp, out_zp);
        let x: std::vec::Vec<i8> = (0..s.in_c * s.in_h * s.in_w).map(|_| g.int8()).collect();
        let n = s.out_c * s.positions().unwrap();
        let mut col = vec![0i8; k];
        let mut want = vec![0i8; n];
        conv2d(&s, &f.lin(), &x, &mut col, &mut want).unwrap();
        let mut got = vec![0x55i8; n];
        if !conv2d_dsp(&s, &f.lin(), &x, &mut col, &mut got, Fused::Floor(i8::MIN)).unwrap() {
            assert!(got.iter().all(|&v| v == 0x55), "{s:?}: declined but wrote");
            return false;
        }
        assert_eq!(got, want, "{s:?}");
        let identity = quantize_multiplier(0.9).unwrap();
        let alpha = quantize_multiplier(0.9 * 0.2).unwrap();
        let table = LeakyTable::new(out_zp, -out_zp / 3, identity, alpha);
        let mut leaky = want.clone();
        table.apply(&mut leaky);
        let mut got = vec![0x55i8; n];
        let act = Fused::Table(&table);
        assert!(conv2d_dsp(&s, &f.lin(), &x, &mut col, &mut got, act).unwrap());
        assert_eq!(got, leaky, "{s:?}, leaky table");
        let floor = out_zp.clamp(-128, 127) as i8;
        relu(&mut want, i32::from(floor));
        let mut got = vec![0x55i8; n];
        let act = Fused::Floor(floor);
        assert!(conv2d_dsp(&s, &f.lin(), &x, &mut col, &mut got, act).unwrap());
        assert_eq!(got, want, "{s:?}, floor {floor}");
        true
    }

    // The cases below hit the plane (the whole buffer and parts of it) and
    // the gather, with quads and without.
    const _: () = assert!(PLANE >= 2704 && PLANE < 3844);
    const _: () = assert!(4 * QUAD_GROUPS >= 256 && 4 * QUAD_GROUPS < 320);

    #[test]
    fn every_patch_source_matches_the_scalar_kernel() {
        let cases = [
            // The firmware's first layer: a 26 x 26 padded plane, 9 taps on
            // padded weights.
            (shape(1, 24, 8, 3, 2, 1), Some(676)),
            // Its second: an 8 x 14 x 14 plane, 72 taps.
            (shape(8, 12, 16, 3, 2, 1), Some(1568)),
            // The novelty demo's second: 16 x 13 x 13, 256 taps, a full quad.
            (shape(16, 13, 32, 4, 2, 0), Some(2704)),
            // 171 taps (padded to 172) from the plane.
            (shape(19, 8, 5, 3, 1, 1), Some(1900)),
            // Past the planes: the byte gather, into quads (1 x 62 x 62).
            (shape(1, 60, 2, 3, 2, 1), Some(3844)),
            // 320 taps: longer than a quad and than the table, so gathered
            // and dotted one position at a time.
            (shape(20, 6, 4, 4, 1, 0), Some(720)),
            (shape(3, 9, 5, 2, 1, 0), Some(243)),
        ];
        for (i, (s, len)) in cases.into_iter().enumerate() {
            assert_eq!(plane_len(&s), len);
            for (in_zp, out_zp) in [(-128, -128), (0, 5), (37, -20), (127, 127)] {
                assert!(against_scalar(s, in_zp, out_zp, i as u32), "{s:?}");
            }
        }
    }

    #[test]
    fn widening_a_row_subtracts_the_zero_point() {
        let src: [i8; 13] = [-128, -1, 0, 1, 127, 5, -77, 100, -100, 64, -64, 3, -3];
        for zp in [-128, -1, 0, 37, 127] {
            for len in 0..=src.len() {
                let mut got = [0x5555i16; 14];
                arm::widen(&src[..len], zp, &mut got[..len]);
                for (i, (&g, &x)) in got.iter().zip(&src).enumerate().take(len) {
                    assert_eq!(i32::from(g), i32::from(x) - zp, "zp {zp} len {len} #{i}");
                }
                assert!(got[len..].iter().all(|&g| g == 0x5555), "wrote past {len}");
            }
        }
    }

    #[test]
    fn a_layer_it_cannot_pad_is_left_to_the_caller() {
        // k = 25 rounds up to 28; 40 rows of 28 bytes exceed the copy.
        const { assert!(40 * 28 > PADDED_WEIGHTS && 36 * 28 <= PADDED_WEIGHTS) };
        assert!(!against_scalar(shape(1, 6, 40, 5, 1, 0), 3, -4, 9));
        // 36 rows of 28 bytes fit.
        assert!(against_scalar(shape(1, 6, 36, 5, 1, 0), 3, -4, 9));
    }
}
