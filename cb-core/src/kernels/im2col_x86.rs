//! im2col panels by 4 x 4 transposes (SSE, part of every x86-64 CPU), for a
//! convolution without padding.
//!
//! A kernel row of one channel is `kw` contiguous input values per output
//! position; a panel stores it as `kw` rows of 16 positions. The general
//! packing in [`super::conv2d`] moves one value at a time into those
//! strided rows. Here four positions' kernel rows are loaded four values at
//! a time and transposed in registers (eight shuffles), so a group of four
//! taps of four lanes costs four loads, eight shuffles and four stores.
//! The panels hold exactly what the general packing writes: the tests
//! compare the bits.

use core::arch::x86_64::{
    __m128, _mm_and_ps, _mm_loadu_ps, _mm_movehl_ps, _mm_movelh_ps, _mm_storeu_ps, _mm_unpackhi_ps,
    _mm_unpacklo_ps,
};

use super::panel::NR;

/// Lanes per transpose.
const L: usize = 4;

/// `v[at..at + 4]` as a register: one load where the four values lie inside
/// `v`, otherwise the values that do and zeros.
#[inline(always)]
fn load4(v: &[f32], at: usize) -> __m128 {
    if let Some(four) = v.get(at..).and_then(|s| s.first_chunk::<L>()) {
        // SAFETY: `four` holds exactly 4 floats; the load is unaligned.
        return unsafe { _mm_loadu_ps(four.as_ptr()) };
    }
    let mut four = [0.0f32; L];
    for (i, x) in four.iter_mut().enumerate() {
        *x = v.get(at + i).copied().unwrap_or(0.0);
    }
    // SAFETY: as above.
    unsafe { _mm_loadu_ps(four.as_ptr()) }
}

/// Rows of a 4 x 4 block: `out[i][l] = rows[l][i]`.
#[inline(always)]
fn transpose(r: [__m128; L]) -> [__m128; L] {
    // SAFETY: SSE is part of every x86-64 CPU; register operations only.
    unsafe {
        let t0 = _mm_unpacklo_ps(r[0], r[1]);
        let t1 = _mm_unpacklo_ps(r[2], r[3]);
        let t2 = _mm_unpackhi_ps(r[0], r[1]);
        let t3 = _mm_unpackhi_ps(r[2], r[3]);
        [
            _mm_movelh_ps(t0, t1),
            _mm_movehl_ps(t1, t0),
            _mm_movelh_ps(t2, t3),
            _mm_movehl_ps(t3, t2),
        ]
    }
}

/// Panel `q`'s row for tap `(ic, ky, kx)` (weight order) gets, in lane
/// `j`, the input value at `(ic, oy * sh + ky, ox * sw + kx)` of position
/// `q * NR + j = oy * out_w + ox`, and zero in lanes past the last of
/// `positions`: what the general packing writes for a layer without
/// padding.
///
/// `plane` and `width` are the input's `in_h * in_w` and `in_w`. Returns
/// `false`, writing nothing, if a receptive field would leave `input`
/// (checked once, for the layer), a size is zero or overflows, or `packed`
/// is shorter than the panels.
#[allow(clippy::too_many_arguments)]
pub(super) fn pack(
    input: &[f32],
    in_c: usize,
    plane: usize,
    width: usize,
    kernel: [usize; 2],
    stride: [usize; 2],
    out_w: usize,
    positions: usize,
    packed: &mut [[f32; NR]],
) -> bool {
    let [kh, kw] = kernel;
    let [sh, sw] = stride;
    let Some(k) = in_c.checked_mul(kh).and_then(|x| x.checked_mul(kw)) else {
        return false;
    };
    if k == 0 || positions == 0 || out_w == 0 || plane == 0 {
        return false;
    }
    let panels = positions.div_ceil(NR);
    let Some(packed) = panels.checked_mul(k).and_then(|len| packed.get_mut(..len)) else {
        return false;
    };
    // Every receptive field inside the input: each kernel row inside its
    // input row, and the last output row's last kernel row inside the
    // input (rows below are whole planes of `in_c`).
    let out_h = positions.div_ceil(out_w);
    let fits = (|| {
        let right = (out_w - 1).checked_mul(sw)?.checked_add(kw)?;
        let bottom = (out_h - 1).checked_mul(sh)?.checked_add(kh)?;
        let len = in_c.checked_mul(plane)?;
        Some(right <= width && bottom.checked_mul(width)? <= plane && len <= input.len())
    })();
    if fits != Some(true) {
        return false;
    }
    for (q, panel) in packed.chunks_exact_mut(k).enumerate() {
        // Lanes below `live` are positions; each lane's top-left input
        // index (a dead lane repeats lane 0's, and is zeroed below), in
        // groups of four.
        let live = (positions - q * NR).min(NR);
        let quads: [[usize; L]; NR / L] = core::array::from_fn(|g| {
            core::array::from_fn(|l| {
                let j = g * L + l;
                let p = q * NR + if j < live { j } else { 0 };
                (p / out_w) * sh * width + (p % out_w) * sw
            })
        });
        // The furthest base of each group, for one bounds check per load
        // of four lanes.
        let reach: [usize; NR / L] = quads.map(|b| b.into_iter().max().unwrap_or(0));
        let groups = live.div_ceil(L);
        // The lanes of the last live group to keep (all bits) or zero.
        let keep = {
            let bits: [u32; L] = core::array::from_fn(|l| {
                if (groups - 1) * L + l < live {
                    u32::MAX
                } else {
                    0
                }
            });
            // SAFETY: `bits` holds exactly 4 words; the load is unaligned.
            unsafe { _mm_loadu_ps(bits.as_ptr().cast()) }
        };
        let far_all = reach.into_iter().max().unwrap_or(0);
        let mut rows = panel.chunks_exact_mut(kw);
        for c in 0..in_c {
            for ky in 0..kh {
                let Some(taps) = rows.next() else {
                    return false;
                };
                let row_off = c * plane + ky * width;
                let ptr = input.as_ptr();
                // A whole panel whose loads all lie inside the input: the
                // sixteen lanes' four-value loads, four transposes and the
                // stores, with no per-group tests.
                if live == NR && far_all + row_off + kw.next_multiple_of(L) <= input.len() {
                    for (kx0, dst) in (0..kw).step_by(L).zip(taps.chunks_mut(L)) {
                        let at = row_off + kx0;
                        // SAFETY: lane `j` reads `quads[g][l] + at .. + 4`,
                        // below `far_all + row_off + kw` rounded up to four,
                        // at most `input.len()` (checked above).
                        let t: [[__m128; L]; NR / L] = quads.map(|b| {
                            transpose(b.map(|x| unsafe { _mm_loadu_ps(ptr.add(x + at)) }))
                        });
                        for (i, row) in dst.iter_mut().enumerate() {
                            for (g, tg) in t.iter().enumerate() {
                                if let Some(&v) = tg.get(i) {
                                    // SAFETY: `g < 4`: lanes `4 g .. 4 g + 4`
                                    // of the row's 16.
                                    unsafe { _mm_storeu_ps(row.as_mut_ptr().add(g * L), v) };
                                }
                            }
                        }
                    }
                    continue;
                }
                for (kx0, dst) in (0..kw).step_by(L).zip(taps.chunks_mut(L)) {
                    for (g, (b, far)) in quads.iter().zip(reach).enumerate().take(groups) {
                        let at = row_off + kx0;
                        let v: [__m128; L] = if far + at + L <= input.len() {
                            // SAFETY: every lane reads `b[l] + at .. b[l] +
                            // at + 4`, below `far + at + 4 <= input.len()`.
                            core::array::from_fn(|l| unsafe { _mm_loadu_ps(ptr.add(b[l] + at)) })
                        } else {
                            core::array::from_fn(|l| load4(input, b[l] + at))
                        };
                        let mut t = transpose(v);
                        if g + 1 == groups && !live.is_multiple_of(L) {
                            // SAFETY: SSE is part of every x86-64 CPU.
                            t = t.map(|x| unsafe { _mm_and_ps(x, keep) });
                        }
                        for (row, t) in dst.iter_mut().zip(t) {
                            // SAFETY: `g < 4`, so lanes `4 g .. 4 g + 4` lie
                            // inside the row's 16.
                            unsafe { _mm_storeu_ps(row.as_mut_ptr().add(g * L), t) };
                        }
                    }
                    for row in dst.iter_mut() {
                        if let Some(d) = row.get_mut(groups * L..) {
                            d.fill(0.0);
                        }
                    }
                }
            }
        }
    }
    true
}
