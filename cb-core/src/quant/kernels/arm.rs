//! The ARMv7E-M (Cortex-M4 / M7) DSP versions of the int8
//! multiply-accumulate loops, built with the `dsp` feature for an `arm`
//! target: `SXTB16` sign-extends two int8 lanes to two int16 halves and
//! `SMLAD` adds two 16 x 16 products to an accumulator in one instruction
//! (the instructions CMSIS-NN's int8 kernels are built on). Like
//! [`super::x86`], they compute int32 sums only; the callers add the bias
//! and requantise (`requant::Prepared`, the scalar arithmetic's bits).
//!
//! # Exactness
//!
//! Every product is of two int16 values inside the int8 (weights) and
//! -255..=255 (inputs minus a zero point) ranges, exact in SMLAD's 32-bit
//! products, and SMLAD's accumulation wraps modulo 2^32 (it only sets the
//! sticky Q flag on overflow), which is what the scalar kernels' wrapping
//! accumulators hold whatever the order of the terms.
//!
//! - convolution ([`dot_four_rows`], [`dot_pair`], [`expand`]): the patch minus
//!   the input zero point is expanded once per output position to int16
//!   pairs in `SXTB16`'s lane order (`[x0, x2]`, `[x1, x3]` per four bytes),
//!   so each weight word needs only its own two `SXTB16`s, shared by four
//!   output positions ([`dot_four_rows`]) or, for one position, each patch load
//!   by two output channels ([`dot_pair`]).
//! - dense: weights `[out, in]` are a convolution's rows at one position:
//!   the input is expanded once and each three rows dotted with it
//!   ([`dot_three`], each input load shared by the three; [`dot_pair`] or
//!   [`dot`] for the last two rows or the last one).

use core::arch::asm;

// `LDRD` / `STRD` with any two free registers are Thumb-2 encodings; ARM
// mode allows even/odd pairs only.
#[cfg(not(cb_thumb))]
compile_error!(
    "cb-core's `dsp` feature needs a Thumb-2 target (thumbv7em-none-eabihf, \
     thumbv7neon-unknown-linux-gnueabihf)"
);

/// `[sext(b0), sext(b2)]` as two int16 halves.
#[inline(always)]
fn sxtb16(x: u32) -> u32 {
    let r: u32;
    // SAFETY: a register-only DSP instruction of every ARMv7E-M core.
    unsafe {
        asm!("sxtb16 {r}, {x}", r = lateout(reg) r, x = in(reg) x,
             options(pure, nomem, nostack, preserves_flags));
    }
    r
}

/// `[sext(b1), sext(b3)]` as two int16 halves.
#[inline(always)]
fn sxtb16_ror8(x: u32) -> u32 {
    let r: u32;
    // SAFETY: as in `sxtb16`.
    unsafe {
        asm!("sxtb16 {r}, {x}, ror #8", r = lateout(reg) r, x = in(reg) x,
             options(pure, nomem, nostack, preserves_flags));
    }
    r
}

/// `acc + lo(a) * lo(b) + hi(a) * hi(b)`, int16 halves, wrapping.
#[inline(always)]
fn smlad(a: u32, b: u32, acc: i32) -> i32 {
    let r: i32;
    // SAFETY: as in `sxtb16`; SMLAD may set the sticky Q flag, which
    // nothing here reads.
    unsafe {
        asm!("smlad {r}, {a}, {b}, {acc}", r = lateout(reg) r, a = in(reg) a,
             b = in(reg) b, acc = in(reg) acc, options(pure, nomem, nostack));
    }
    r
}

/// `[lo(a) - lo(b), hi(a) - hi(b)]`, int16 halves, wrapping.
#[inline(always)]
fn ssub16(a: u32, b: u32) -> u32 {
    let r: u32;
    // SAFETY: as in `sxtb16`; SSUB16 sets the GE flags, which nothing here
    // reads.
    unsafe {
        asm!("ssub16 {r}, {a}, {b}", r = lateout(reg) r, a = in(reg) a,
             b = in(reg) b, options(pure, nomem, nostack));
    }
    r
}

/// Four weight bytes as a little-endian word (one unaligned `LDR` on
/// ARMv7-M).
#[inline(always)]
pub(super) fn word(b: &[u8; 4]) -> u32 {
    u32::from_le_bytes(*b)
}

/// Four int8 values as a little-endian word.
#[inline(always)]
fn word_i8(b: &[i8; 4]) -> u32 {
    u32::from_le_bytes(b.map(|x| x as u8))
}

/// `[a, b]` as two int16 halves (`a` and `b` in the int16 range).
#[inline(always)]
pub(super) fn pair(a: i32, b: i32) -> u32 {
    (a as u32 & 0xffff) | ((b as u32) << 16)
}

/// `acc` plus one group of four taps: the weight bytes `w` against the
/// group's two expanded input words `x` ([`expand`]'s lane order), two
/// `SXTB16`s and two `SMLAD`s: the loops' tails and [`dot`].
#[inline(always)]
fn dot_group(w: &[u8; 4], x: &[u32; 2], acc: i32) -> i32 {
    let u = word(w);
    smlad(sxtb16_ror8(u), x[1], smlad(sxtb16(u), x[0], acc))
}

/// The first `4 * out.len() / 2` bytes of `x` minus the zero point `zp`
/// (an int8, so every difference is in -255..=255) as int16 pairs in
/// SXTB16's lane order: `out[2j] = [x[4j], x[4j+2]] - zp`, `out[2j+1] =
/// [x[4j+1], x[4j+3]] - zp`.
#[inline]
pub(super) fn expand(x: &[i8], zp: i32, out: &mut [u32]) {
    let z = pair(zp, zp);
    for (w, o) in x.as_chunks::<4>().0.iter().zip(out.as_chunks_mut::<2>().0) {
        let v = word_i8(w);
        *o = [ssub16(sxtb16(v), z), ssub16(sxtb16_ror8(v), z)];
    }
}

/// `sum_i w0[i] * x[i]` and `sum_i w1[i] * x[i]` over the whole words of
/// the patch (`xq` from [`expand`]), wrapping: the groups of four taps that
/// both rows and `xq` hold. Two groups per pass of the loop, in registers:
/// one `LDRD` of the patch, one `LDR` per row, two `SXTB16` and two `SMLAD`
/// per row and group, 24 instructions per 16 multiply-accumulates (the
/// compiler's loop of the same arithmetic took 14 per 8); an odd last group
/// after the loop. Out of line so that its accumulators stay in registers.
#[inline(never)]
pub(super) fn dot_pair(w0: &[u8], w1: &[u8], xq: &[u32]) -> (i32, i32) {
    let (w0, _) = w0.as_chunks::<4>();
    let (w1, _) = w1.as_chunks::<4>();
    let (x, _) = xq.as_chunks::<2>();
    let groups = w0.len().min(w1.len()).min(x.len());
    let (mut a0, mut a1) = (0i32, 0i32);
    let passes = groups / 2;
    if passes > 0 {
        // SAFETY: pass `g` reads the words `2g` and `2g + 1` of both rows
        // (unaligned `LDR`s are allowed on ARMv7-M) and the pairs `2g` and
        // `2g + 1` of `xq` (`LDRD`s of a word-aligned `[u32]`), all inside
        // the slices since `2 * passes <= groups`. Only registers are
        // written; the flags are clobbered by `subs`.
        unsafe {
            asm!(
                "2:",
                "ldrd {x0}, {x1}, [{xp}], #8",
                "ldr {u}, [{p0}], #4",
                "ldr {v}, [{p1}], #4",
                "sxtb16 {t}, {u}",
                "smlad {a0}, {t}, {x0}, {a0}",
                "sxtb16 {u}, {u}, ror #8",
                "smlad {a0}, {u}, {x1}, {a0}",
                "sxtb16 {t}, {v}",
                "smlad {a1}, {t}, {x0}, {a1}",
                "sxtb16 {v}, {v}, ror #8",
                "smlad {a1}, {v}, {x1}, {a1}",
                "ldrd {x0}, {x1}, [{xp}], #8",
                "ldr {u}, [{p0}], #4",
                "ldr {v}, [{p1}], #4",
                "sxtb16 {t}, {u}",
                "smlad {a0}, {t}, {x0}, {a0}",
                "sxtb16 {u}, {u}, ror #8",
                "smlad {a0}, {u}, {x1}, {a0}",
                "sxtb16 {t}, {v}",
                "smlad {a1}, {t}, {x0}, {a1}",
                "sxtb16 {v}, {v}, ror #8",
                "smlad {a1}, {v}, {x1}, {a1}",
                "subs {n}, {n}, #1",
                "bne 2b",
                xp = inout(reg) xq.as_ptr() => _,
                p0 = inout(reg) w0.as_ptr() => _,
                p1 = inout(reg) w1.as_ptr() => _,
                n = inout(reg) passes => _,
                a0 = inout(reg) a0,
                a1 = inout(reg) a1,
                x0 = out(reg) _,
                x1 = out(reg) _,
                u = out(reg) _,
                v = out(reg) _,
                t = out(reg) _,
                options(pure, readonly, nostack),
            );
        }
    }
    if groups % 2 == 1
        && let (Some(u), Some(v), Some(x)) =
            (w0.get(groups - 1), w1.get(groups - 1), x.get(groups - 1))
    {
        a0 = dot_group(u, x, a0);
        a1 = dot_group(v, x, a1);
    }
    (a0, a1)
}

/// One group of four taps of [`dot_three`]'s three rows: one `LDRD` of the
/// expanded input, then per row one `LDR` (rows 1 and 2 at one and two
/// strides past row 0, row 0 last with its post-increment), two `SXTB16`s
/// and two `SMLAD`s: 16 instructions per 12 multiply-accumulates.
macro_rules! three_rows_group {
    () => {
        concat!(
            "ldrd {x0}, {x1}, [{xp}], #8\n",
            "ldr {u}, [{p}, {s}]\n",
            "sxtb16 {t}, {u}\n",
            "smlad {a1}, {t}, {x0}, {a1}\n",
            "sxtb16 {u}, {u}, ror #8\n",
            "smlad {a1}, {u}, {x1}, {a1}\n",
            "ldr {u}, [{p}, {s}, lsl #1]\n",
            "sxtb16 {t}, {u}\n",
            "smlad {a2}, {t}, {x0}, {a2}\n",
            "sxtb16 {u}, {u}, ror #8\n",
            "smlad {a2}, {u}, {x1}, {a2}\n",
            "ldr {u}, [{p}], #4\n",
            "sxtb16 {t}, {u}\n",
            "smlad {a0}, {t}, {x0}, {a0}\n",
            "sxtb16 {u}, {u}, ror #8\n",
            "smlad {a0}, {u}, {x1}, {a0}\n",
        )
    };
}

/// Groups of four taps per pass of [`dot_three`]'s loop.
const THREE_ROWS_UNROLL: usize = 4;

/// `sum_i w_r[i] * x[i]` for the three rows `w_r = w[r * stride..]`, `r =
/// 0, 1, 2`, over the whole words of the expanded input `xq` ([`expand`])
/// that the rows hold (`stride` bytes each, or the input's length if
/// shorter), wrapping: a dense layer's rows, each input load shared by
/// three rows. Four groups per pass of the loop, in registers: 66
/// instructions per 48 multiply-accumulates (1.375 per MAC, where
/// [`dot_pair`]'s two rows take 1.5); the last `groups mod 4` groups after
/// the loop. Returns `None` if `w` is shorter than `3 * stride` (or that
/// overflows).
#[inline(never)]
pub(super) fn dot_three(w: &[u8], stride: usize, xq: &[u32]) -> Option<(i32, i32, i32)> {
    let two = stride.checked_mul(2)?;
    let rows = [
        w.get(..stride)?,
        w.get(stride..two)?,
        w.get(two..two.checked_add(stride)?)?,
    ];
    let (x, _) = xq.as_chunks::<2>();
    let groups = (stride / 4).min(x.len());
    let (mut a0, mut a1, mut a2) = (0i32, 0i32, 0i32);
    let passes = groups / THREE_ROWS_UNROLL;
    if passes > 0 {
        // SAFETY: pass `g` reads the words `4g..4g + 4` of row 0 at `w[4
        // (4g + j)..]`, and the same words of rows 1 and 2 one and two
        // `stride`s further (unaligned `LDR`s are allowed on ARMv7-M): all
        // inside `w[..3 stride]`, which the `get`s above checked (so `2 stride`, the
        // shifted register offset, does not overflow either), since
        // `4 (4 passes) <= 4 groups <= stride`. It reads the pairs `4g..4g +
        // 4` of `xq` (`LDRD`s of a word-aligned `[u32]`), inside since
        // `4 passes <= groups <= x.len()`. Only registers are written;
        // `subs` clobbers the flags.
        unsafe {
            asm!(
                "2:",
                three_rows_group!(),
                three_rows_group!(),
                three_rows_group!(),
                three_rows_group!(),
                "subs {n}, {n}, #1",
                "bne 2b",
                xp = inout(reg) xq.as_ptr() => _,
                p = inout(reg) w.as_ptr() => _,
                s = in(reg) stride,
                n = inout(reg) passes => _,
                a0 = inout(reg) a0,
                a1 = inout(reg) a1,
                a2 = inout(reg) a2,
                x0 = out(reg) _,
                x1 = out(reg) _,
                u = out(reg) _,
                t = out(reg) _,
                options(pure, readonly, nostack),
            );
        }
    }
    let done = passes * THREE_ROWS_UNROLL;
    let [r0, r1, r2] = rows.map(|r| r.as_chunks::<4>().0);
    for g in done..groups {
        let (Some(x), Some(u0), Some(u1), Some(u2)) = (x.get(g), r0.get(g), r1.get(g), r2.get(g))
        else {
            break;
        };
        a0 = dot_group(u0, x, a0);
        a1 = dot_group(u1, x, a1);
        a2 = dot_group(u2, x, a2);
    }
    Some((a0, a1, a2))
}

/// One group of four taps of four output positions' patches in [`expand`]'s
/// layout: a quad is a slice of them, `quad[g][2p..2p + 2]` position `p`'s
/// two words of group `g`, so one group of all four positions is 32
/// contiguous bytes and the patch length has no bound from `LDRD`'s
/// immediate offsets.
pub(super) type QuadGroup = [u32; 8];

/// `sum_i w_c[i] * x_p[i]` for four output positions `p` and each of
/// `rows` weight rows `c` (`w` holds them back to back, `4 * groups` bytes
/// each), over the rows' `4 * groups` taps: `xq` holds the four positions'
/// patches, `groups` of [`QuadGroup`]. Row `c`'s four sums go to `sums[c * STRIDE..][..4]`.
/// Each weight word is loaded and split (`SXTB16`) once for the four
/// positions: 17 instructions per 16 multiply-accumulates, where
/// [`dot_pair`]'s two channels at one position take 12 per 8; the rows are
/// a loop of the same assembly (its state between rows in a four-word
/// context on the stack: 15 instructions per row, where a call per row and
/// the copy of its sums took about 35). Returns `false`, writing nothing,
/// if `xq` is empty, or `w` or `sums` is too short.
#[inline(never)]
pub(super) fn dot_four_rows<const STRIDE: usize>(
    w: &[u8],
    rows: usize,
    xq: &[QuadGroup],
    sums: &mut [i32],
) -> bool {
    let groups = xq.len();
    let bytes = rows.checked_mul(groups).and_then(|n| n.checked_mul(4));
    let reach = rows
        .checked_sub(1)
        .and_then(|r| r.checked_mul(STRIDE))
        .and_then(|r| r.checked_add(4));
    let (Some(bytes), Some(reach)) = (bytes, reach) else {
        return false;
    };
    if groups == 0 || bytes > w.len() || reach > sums.len() {
        return false;
    }
    // xq's address, groups, the next row's sums, rows left.
    let mut ctx = [
        xq.as_ptr() as usize,
        groups,
        sums.as_mut_ptr() as usize,
        rows,
    ];
    // SAFETY: row `c < rows` reads the `groups` weight words at `w[4 (c
    // groups + g)..][..4]` (inside `w`: `bytes <= w.len()`, checked above;
    // unaligned loads are allowed on ARMv7-M) and the eight words of group
    // `g < groups = xq.len()` of `xq` (word-aligned),
    // then writes `sums[c * STRIDE..][..4]` (inside: `reach <= sums.len()`;
    // `STRD` needs the word alignment an `i32` has) and the context words 2
    // and 3 (a local `[usize; 4]`). The flags are clobbered.
    unsafe {
        asm!(
            "3:",
            "ldr {x}, [{c}]",
            "ldr {n}, [{c}, #4]",
            "movs {a0}, #0",
            "movs {a1}, #0",
            "movs {a2}, #0",
            "movs {a3}, #0",
            "2:",
            "ldr {u}, [{w}], #4",
            "sxtb16 {t}, {u}",
            "sxtb16 {u}, {u}, ror #8",
            "ldrd {x0}, {x1}, [{x}, #8]",
            "smlad {a1}, {t}, {x0}, {a1}",
            "smlad {a1}, {u}, {x1}, {a1}",
            "ldrd {x0}, {x1}, [{x}, #16]",
            "smlad {a2}, {t}, {x0}, {a2}",
            "smlad {a2}, {u}, {x1}, {a2}",
            "ldrd {x0}, {x1}, [{x}, #24]",
            "smlad {a3}, {t}, {x0}, {a3}",
            "smlad {a3}, {u}, {x1}, {a3}",
            "ldrd {x0}, {x1}, [{x}], #32",
            "smlad {a0}, {t}, {x0}, {a0}",
            "smlad {a0}, {u}, {x1}, {a0}",
            "subs {n}, {n}, #1",
            "bne 2b",
            "ldr {u}, [{c}, #8]",
            "strd {a0}, {a1}, [{u}]",
            "strd {a2}, {a3}, [{u}, #8]",
            "add {u}, {u}, #{sb}",
            "str {u}, [{c}, #8]",
            "ldr {u}, [{c}, #12]",
            "subs {u}, {u}, #1",
            "str {u}, [{c}, #12]",
            "bne 3b",
            c = in(reg) ctx.as_mut_ptr(),
            w = inout(reg) w.as_ptr() => _,
            x = out(reg) _,
            n = out(reg) _,
            a0 = out(reg) _,
            a1 = out(reg) _,
            a2 = out(reg) _,
            a3 = out(reg) _,
            u = out(reg) _,
            t = out(reg) _,
            x0 = out(reg) _,
            x1 = out(reg) _,
            sb = const STRIDE * 4,
            options(nostack),
        );
    }
    true
}

pub(super) use crate::kernels::taps::Taps;

/// The patch of `taps.offsets().len() / 4` groups of four taps from the
/// int16 plane `plane` into `out`, group `g`'s two words at `out[STRIDE g..]
/// [..2]` (`STRIDE` 2: one patch, contiguous; 8: one position of a quad of
/// [`QuadGroup`]s): halfword `h` is the value at byte offset `taps.offsets()[h]`,
/// so the table decides the lane order (it is written in [`expand`]'s).
/// Four taps per pass of the loop: two `LDRD`s of offsets, four `LDRH`s,
/// two `PKHBT`s, one `STRD` and the loop's two (2.75 instructions per tap,
/// where gathering the bytes and expanding them took about 20). Returns
/// `false`, writing nothing, if the table is empty or its length not a
/// multiple of four, the plane is shorter than the table reaches, `STRIDE`
/// is below 2, or `out` is shorter than `STRIDE (n - 1) + 2` words for `n`
/// groups.
#[inline(never)]
pub(super) fn gather_table<const STRIDE: usize>(
    plane: &[i16],
    taps: &Taps<'_>,
    out: &mut [u32],
) -> bool {
    let offsets = taps.offsets();
    let n = offsets.len() / 4;
    let reach = n
        .checked_sub(1)
        .and_then(|g| g.checked_mul(STRIDE))
        .and_then(|w| w.checked_add(2));
    if !taps.fits(0, plane.len().saturating_mul(2))
        || !offsets.len().is_multiple_of(4)
        || reach.is_none_or(|r| out.len() < r)
        || STRIDE < 2
    {
        return false;
    }
    // SAFETY: pass `g < n` reads offsets `4g..4g + 4` (inside the table,
    // whose length is `4n`; a `[u32]` is word-aligned, as `LDRD` needs),
    // four halfwords of `plane` at those byte offsets (each below the
    // table's reach, which the check above keeps inside the plane), and
    // writes words `STRIDE g` and `STRIDE g + 1` of `out` (inside: `n >= 1`
    // and `STRIDE (n - 1) + 2 <= out.len()`, checked above; word-aligned).
    // The flags are clobbered by `subs`.
    unsafe {
        asm!(
            "2:",
            "ldrd {a}, {b}, [{t}], #8",
            "ldrd {c}, {d}, [{t}], #8",
            "ldrh {a}, [{p}, {a}]",
            "ldrh {b}, [{p}, {b}]",
            "ldrh {c}, [{p}, {c}]",
            "ldrh {d}, [{p}, {d}]",
            "pkhbt {a}, {a}, {b}, lsl #16",
            "pkhbt {c}, {c}, {d}, lsl #16",
            "strd {a}, {c}, [{o}], #{sb}",
            "subs {n}, {n}, #1",
            "bne 2b",
            t = inout(reg) offsets.as_ptr() => _,
            p = in(reg) plane.as_ptr(),
            o = inout(reg) out.as_mut_ptr() => _,
            n = inout(reg) n => _,
            a = out(reg) _,
            b = out(reg) _,
            c = out(reg) _,
            d = out(reg) _,
            sb = const STRIDE * 4,
            options(nostack),
        );
    }
    true
}

/// `dst[i] = src[i] - zp` as int16 for the shorter of the two (`zp` an
/// int8, so every difference is in -255..=255), four values per pass of the
/// loop: one `LDR`, two `SXTB16`, two `SSUB16`, a `PKHBT` and a `PKHTB`
/// back into natural order, two `STR`s (unaligned stores are allowed on
/// ARMv7-M) and the loop's two (2.75 instructions per value, where the
/// compiler's loop took 4.75); the last `len mod 4` one by one.
#[inline(never)]
pub(super) fn widen(src: &[i8], zp: i32, dst: &mut [i16]) {
    let len = src.len().min(dst.len());
    let (src, dst) = (
        src.get(..len).unwrap_or(&[]),
        dst.get_mut(..len).unwrap_or(&mut []),
    );
    let n = len / 4;
    if n > 0 {
        // SAFETY: pass `g < n` reads `src[4g..4g + 4]` and writes
        // `dst[4g..4g + 4]` (8 bytes), both inside (`4n <= len`); only
        // registers are written besides; `subs` and `SSUB16` clobber the
        // flags.
        unsafe {
            asm!(
                "2:",
                "ldr {v}, [{s}], #4",
                "sxtb16 {a}, {v}",
                "sxtb16 {v}, {v}, ror #8",
                "ssub16 {a}, {a}, {z}",
                "ssub16 {v}, {v}, {z}",
                "pkhbt {b}, {a}, {v}, lsl #16",
                "pkhtb {a}, {v}, {a}, asr #16",
                "str {b}, [{d}], #4",
                "str {a}, [{d}], #4",
                "subs {n}, {n}, #1",
                "bne 2b",
                s = inout(reg) src.as_ptr() => _,
                d = inout(reg) dst.as_mut_ptr() => _,
                n = inout(reg) n => _,
                z = in(reg) pair(zp, zp),
                v = out(reg) _,
                a = out(reg) _,
                b = out(reg) _,
                options(nostack),
            );
        }
    }
    for (d, &v) in dst.iter_mut().zip(src).skip(4 * n) {
        *d = (i32::from(v) - zp) as i16;
    }
}

/// [`dot_pair`] for one row.
#[inline(never)]
pub(super) fn dot(w: &[u8], xq: &[u32]) -> i32 {
    let mut a = 0i32;
    for (u, x) in w.as_chunks::<4>().0.iter().zip(xq.as_chunks::<2>().0) {
        a = dot_group(u, x, a);
    }
    a
}
