//! The aarch64 NEON versions of the f32 hot loops ([`crate::simd`] picks
//! them at [`crate::simd::Level::Neon`], which every aarch64 CPU has). Each
//! computes what its portable twin in [`super::gemm`] or [`super::dense`]
//! computes, in the same order, with one rounding per multiply-add (`FMLA`),
//! as the AVX2 + FMA tiles do; the tests run every level on the same inputs.
//!
//! NEON is part of the AArch64 base architecture and enabled in every Rust
//! aarch64 target, so these functions are safe to call; the intrinsics are
//! still `unsafe` in `core::arch`, and the loads and stores read and write
//! whole fixed-size arrays.

use core::arch::aarch64::{float32x4_t, vdupq_n_f32, vfmaq_f32, vld1q_f32, vst1q_f32};

use super::panel::{MR, NR};

/// Lanes of one NEON register.
const L: usize = 4;
/// Registers per packed panel row.
const V: usize = NR / L;

/// The `NR` lanes of a panel row as registers.
#[inline(always)]
fn load_row(v: &[f32; NR]) -> [float32x4_t; V] {
    let (quads, _) = v.as_chunks::<L>();
    // SAFETY: each `q` holds exactly 4 floats; NEON is always present on
    // aarch64.
    core::array::from_fn(|i| unsafe { vld1q_f32(quads[i].as_ptr()) })
}

/// Registers back to `NR` lanes.
#[inline(always)]
fn store_row(r: [float32x4_t; V]) -> [f32; NR] {
    let mut out = [0.0f32; NR];
    for (dst, v) in out.as_chunks_mut::<L>().0.iter_mut().zip(r) {
        // SAFETY: `dst` holds exactly 4 floats.
        unsafe { vst1q_f32(dst.as_mut_ptr(), v) };
    }
    out
}

/// `x` in every lane.
#[inline(always)]
fn splat(x: f32) -> float32x4_t {
    // SAFETY: a register-only NEON instruction.
    unsafe { vdupq_n_f32(x) }
}

/// `acc + a * b`, one rounding.
#[inline(always)]
fn fma(acc: float32x4_t, a: float32x4_t, b: float32x4_t) -> float32x4_t {
    // SAFETY: a register-only NEON instruction.
    unsafe { vfmaq_f32(acc, a, b) }
}

/// Four rows of `A` against every panel: [`super::gemm`]'s `tile4`, a 4 x
/// 16 tile in 16 of the 32 vector registers.
pub(super) fn tile4(
    a: [(&[[u8; 4]], f32); MR],
    packed: &[[f32; NR]],
    k: usize,
    n: usize,
    mut out: [&mut [f32]; MR],
) {
    let [(a0, b0), (a1, b1), (a2, b2), (a3, b3)] = a;
    for (q, panel) in packed.chunks_exact(k).enumerate() {
        let c0 = q * NR;
        if c0 >= n {
            break;
        }
        let mut acc = [b0, b1, b2, b3].map(|b| [splat(b); V]);
        for ((((bv, w0), w1), w2), w3) in panel.iter().zip(a0).zip(a1).zip(a2).zip(a3) {
            let b = load_row(bv);
            for (acc_row, w) in acc.iter_mut().zip([w0, w1, w2, w3]) {
                let wv = splat(f32::from_le_bytes(*w));
                for (a, &bq) in acc_row.iter_mut().zip(&b) {
                    *a = fma(*a, wv, bq);
                }
            }
        }
        for (dst, acc_row) in out.iter_mut().zip(acc) {
            let row = store_row(acc_row);
            if let Some(d) = dst.get_mut(c0..) {
                for (o, v) in d.iter_mut().zip(&row) {
                    *o = *v;
                }
            }
        }
    }
}

/// One row of `A` against every panel: [`super::gemm`]'s `tile1`.
pub(super) fn tile1(a: &[[u8; 4]], bias: f32, packed: &[[f32; NR]], k: usize, out: &mut [f32]) {
    for (panel, dst) in packed.chunks_exact(k).zip(out.chunks_mut(NR)) {
        let mut acc = [splat(bias); V];
        for (bv, w) in panel.iter().zip(a) {
            let wv = splat(f32::from_le_bytes(*w));
            for (a, bq) in acc.iter_mut().zip(load_row(bv)) {
                *a = fma(*a, wv, bq);
            }
        }
        for (o, v) in dst.iter_mut().zip(&store_row(acc)) {
            *o = *v;
        }
    }
}

/// Four weights of a row as a register.
#[inline(always)]
fn load_words(w: &[[u8; 4]; L]) -> float32x4_t {
    let v = w.map(f32::from_le_bytes);
    // SAFETY: `v` holds exactly 4 floats.
    unsafe { vld1q_f32(v.as_ptr()) }
}

/// One block of 32 outputs of a dense layer: `acc[j] = init[j] + sum_i
/// x[i] * row_i[c0 + j]` over the rows whose input is non-zero, as
/// [`super::dense`]'s portable loop (8 of the 32 registers).
pub(super) fn dense_block32<'w>(
    x: &[f32],
    rows: impl Iterator<Item = &'w [[u8; 4]]>,
    c0: usize,
    init: &[f32; 32],
) -> [f32; 32] {
    let mut acc = [splat(0.0); 32 / L];
    for (a, b) in acc.iter_mut().zip(init.as_chunks::<L>().0) {
        // SAFETY: `b` holds exactly 4 floats.
        *a = unsafe { vld1q_f32(b.as_ptr()) };
    }
    for (&xi, row) in x.iter().zip(rows) {
        if xi == 0.0 {
            continue;
        }
        let Some(ws) = row.get(c0..c0 + 32) else {
            continue;
        };
        let xv = splat(xi);
        for (a, w) in acc.iter_mut().zip(ws.as_chunks::<L>().0) {
            *a = fma(*a, xv, load_words(w));
        }
    }
    let mut out = [0.0f32; 32];
    for (dst, a) in out.as_chunks_mut::<L>().0.iter_mut().zip(acc) {
        // SAFETY: `dst` holds exactly 4 floats.
        unsafe { vst1q_f32(dst.as_mut_ptr(), a) };
    }
    out
}
