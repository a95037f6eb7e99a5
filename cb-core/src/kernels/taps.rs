//! Tap tables for the 32-bit ARM convolutions (the Cortex-M4's): a patch
//! is the values at fixed byte offsets from its top-left corner in a plane
//! with no padding, so one table, checked once, serves every output
//! position. The f32 GEMM's panels are gathered through it here
//! ([`gather_lanes`], four positions per pass), and the int8 DSP
//! convolution's expanded patches in `quant::kernels::arm`.

use core::arch::asm;

/// Byte offsets into a plane of `width`-byte values, one per tap, with the
/// furthest byte any of them reads, so that one length check per patch
/// keeps every load in bounds.
#[derive(Clone, Copy)]
pub(crate) struct Taps<'a> {
    offsets: &'a [u32],
    /// One past the last byte any offset reads.
    reach: usize,
}

impl<'a> Taps<'a> {
    /// The table of `width`-byte values, or `None` if it is empty.
    pub(crate) fn new(offsets: &'a [u32], width: usize) -> Option<Self> {
        let far = offsets.iter().copied().max()?;
        Some(Self {
            offsets,
            reach: usize::try_from(far).ok()?.checked_add(width)?,
        })
    }

    /// The offsets, in bytes.
    pub(crate) fn offsets(&self) -> &'a [u32] {
        self.offsets
    }

    /// Whether a patch whose top-left value is `base` bytes into a plane of
    /// `len` bytes lies inside it.
    pub(crate) fn fits(&self, base: usize, len: usize) -> bool {
        base.checked_add(self.reach).is_some_and(|end| end <= len)
    }
}

/// Four output positions' patches as GEMM panel rows: `out[r][j]` is the
/// value at byte offset `taps.offsets()[r]` from lane `j`'s top-left value
/// `plane[bases[j]]` (copied as its bits), for every tap `r`. One pass of
/// the loop is a tap: an offset load, four `LDR`s, two `STRD`s and the
/// loop's two (2.25 instructions per value, where the compiler's packing
/// took about 12). Returns `false`, writing nothing, if a patch leaves the
/// plane or `out` has fewer rows than the table.
#[inline(never)]
pub(crate) fn gather_lanes(
    plane: &[f32],
    bases: [usize; 4],
    taps: &Taps<'_>,
    out: &mut [[f32; 4]],
) -> bool {
    let offsets = taps.offsets();
    let n = offsets.len();
    let len = plane.len().saturating_mul(4);
    if n == 0 || out.len() < n || !bases.iter().all(|&b| taps.fits(b.saturating_mul(4), len)) {
        return false;
    }
    let q = bases.map(|b| plane.as_ptr().wrapping_add(b));
    // SAFETY: pass `r < n` reads offset `r` of the table (length `n`), the
    // words at byte offset `offsets[r]` from each lane's base (each below
    // `reach` from a base that `fits` the plane, checked above; ARMv7
    // allows the unaligned case, though an f32 plane is aligned), and
    // writes row `r` of `out` (16 bytes, inside: `out.len() >= n`; `STRD`
    // needs word alignment, which `[f32; 4]` has). The flags are
    // clobbered by `subs`.
    unsafe {
        asm!(
            "2:",
            "ldr {f}, [{t}], #4",
            "ldr {a}, [{q0}, {f}]",
            "ldr {b}, [{q1}, {f}]",
            "ldr {c}, [{q2}, {f}]",
            "ldr {d}, [{q3}, {f}]",
            "strd {a}, {b}, [{o}], #8",
            "strd {c}, {d}, [{o}], #8",
            "subs {n}, {n}, #1",
            "bne 2b",
            t = inout(reg) offsets.as_ptr() => _,
            o = inout(reg) out.as_mut_ptr() => _,
            n = inout(reg) n => _,
            q0 = in(reg) q[0],
            q1 = in(reg) q[1],
            q2 = in(reg) q[2],
            q3 = in(reg) q[3],
            f = out(reg) _,
            a = out(reg) _,
            b = out(reg) _,
            c = out(reg) _,
            d = out(reg) _,
            options(nostack),
        );
    }
    true
}
