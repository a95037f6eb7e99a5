//! The ARMv7E-M (Cortex-M4 / M7) DSP versions of the int8
//! multiply-accumulate loops, built with the `dsp` feature for an `arm`
//! target: `SXTB16` sign-extends two int8 lanes to two int16 halves and
//! `SMLAD` adds two 16 x 16 products to an accumulator in one instruction
//! (the instructions CMSIS-NN's int8 kernels are built on). Like
//! [`super::x86`], they compute int32 sums only; the bias, the input zero
//! point and the requantisation are added by the callers with the scalar
//! code.
//!
//! # Exactness
//!
//! Every product is of two int16 values inside the int8 (weights) and
//! -255..=255 (inputs minus a zero point) ranges, exact in SMLAD's 32-bit
//! products, and SMLAD's accumulation wraps modulo 2^32 (it only sets the
//! sticky Q flag on overflow), which is what the scalar kernels' wrapping
//! accumulators hold whatever the order of the terms.
//!
//! - convolution ([`dot_pair`], [`expand`]): the patch is expanded once per
//!   output position to int16 pairs in `SXTB16`'s lane order (`[x0, x2]`,
//!   `[x1, x3]` per four bytes), so each weight word needs only its own two
//!   `SXTB16`s; two output channels share each patch load.
//! - dense ([`dense_quad`]): weights are `[in, out]`, so the two inputs of a
//!   pair sit a row apart; `PKHBT` / `PKHTB` pair them per output after
//!   `SXTB16`.

use core::arch::asm;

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

/// `[lo(a), lo(b)]`.
#[inline(always)]
fn pack_low(a: u32, b: u32) -> u32 {
    let r: u32;
    // SAFETY: as in `sxtb16`.
    unsafe {
        asm!("pkhbt {r}, {a}, {b}, lsl #16", r = lateout(reg) r, a = in(reg) a,
             b = in(reg) b, options(pure, nomem, nostack, preserves_flags));
    }
    r
}

/// `[hi(a), hi(b)]`.
#[inline(always)]
fn pack_high(a: u32, b: u32) -> u32 {
    let r: u32;
    // SAFETY: as in `sxtb16`. PKHTB puts `b`'s top half on top and the top
    // half of `a` (shifted down) below.
    unsafe {
        asm!("pkhtb {r}, {b}, {a}, asr #16", r = lateout(reg) r, a = in(reg) a,
             b = in(reg) b, options(pure, nomem, nostack, preserves_flags));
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

/// The first `4 * out.len() / 2` bytes of `x` as int16 pairs in SXTB16's
/// lane order: `out[2j] = [x[4j], x[4j+2]]`, `out[2j+1] = [x[4j+1],
/// x[4j+3]]`.
#[inline]
pub(super) fn expand(x: &[i8], out: &mut [u32]) {
    for (w, o) in x.as_chunks::<4>().0.iter().zip(out.as_chunks_mut::<2>().0) {
        let v = word_i8(w);
        *o = [sxtb16(v), sxtb16_ror8(v)];
    }
}

/// `sum_i w0[i] * x[i]` and `sum_i w1[i] * x[i]` over the whole words of
/// the patch (`xq` from [`expand`]), wrapping. Out of line so that its two
/// accumulators stay in registers (inlined into the kernel they were
/// spilled to the stack on every step).
#[inline(never)]
pub(super) fn dot_pair(w0: &[u8], w1: &[u8], xq: &[u32]) -> (i32, i32) {
    let (mut a0, mut a1) = (0i32, 0i32);
    let (w0, _) = w0.as_chunks::<4>();
    let (w1, _) = w1.as_chunks::<4>();
    for ((u, v), x) in w0.iter().zip(w1).zip(xq.as_chunks::<2>().0) {
        let (u, v) = (word(u), word(v));
        a0 = smlad(sxtb16(u), x[0], a0);
        a0 = smlad(sxtb16_ror8(u), x[1], a0);
        a1 = smlad(sxtb16(v), x[0], a1);
        a1 = smlad(sxtb16_ror8(v), x[1], a1);
    }
    (a0, a1)
}

/// [`dot_pair`] for one row.
#[inline(never)]
pub(super) fn dot(w: &[u8], xq: &[u32]) -> i32 {
    let mut a = 0i32;
    for (u, x) in w.as_chunks::<4>().0.iter().zip(xq.as_chunks::<2>().0) {
        let u = word(u);
        a = smlad(sxtb16(u), x[0], a);
        a = smlad(sxtb16_ror8(u), x[1], a);
    }
    a
}

/// Dense sums of four consecutive outputs `o..o+4` over the input pairs
/// `(2j, 2j+1)` of `xp` (`[x[2j] - zp, x[2j+1] - zp]` as int16 halves):
/// `w` is the weight `[in, out]` with rows `outputs` bytes long, of which
/// the first `2 * xp.len()` rows are read. Returns the four wrapping sums
/// (zero where a row is too short, which the caller's lengths rule out).
#[inline(never)]
pub(super) fn dense_quad(xp: &[u32], w: &[u8], outputs: usize, o: usize) -> [i32; 4] {
    let mut a = [0i32; 4];
    let (Some(stride), true) = (outputs.checked_mul(2), o + 4 <= outputs) else {
        return a;
    };
    for (&p, rows) in xp.iter().zip(w.chunks_exact(stride)) {
        let Some((r0, r1)) = rows.split_at_checked(outputs) else {
            return a;
        };
        let (Some(u), Some(v)) = (
            r0.get(o..).and_then(|r| r.first_chunk::<4>()),
            r1.get(o..).and_then(|r| r.first_chunk::<4>()),
        ) else {
            return a;
        };
        // u = w[2j][o..o+4], v = w[2j+1][o..o+4]
        let (u, v) = (word(u), word(v));
        let (ue, ve) = (sxtb16(u), sxtb16(v)); // outputs o and o+2
        let (uo, vo) = (sxtb16_ror8(u), sxtb16_ror8(v)); // outputs o+1 and o+3
        a[0] = smlad(pack_low(ue, ve), p, a[0]);
        a[2] = smlad(pack_high(ue, ve), p, a[2]);
        a[1] = smlad(pack_low(uo, vo), p, a[1]);
        a[3] = smlad(pack_high(uo, vo), p, a[3]);
    }
    a
}
