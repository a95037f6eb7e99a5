//! Which vector instructions the f32 and int8 kernels use, chosen at run
//! time.
//!
//! Binaries are built for the baseline of their target (plain x86-64:
//! SSE2), so they run on any CPU of it; the hot loops (the convolution
//! GEMM's register tiles and the dense layers, [`crate::kernels`]) also have
//! AVX2 + FMA versions, taken when the CPU and the operating system support
//! them. Detection uses `cpuid` and `xgetbv` directly (no `std`), once, and
//! is cached. Every level computes the same sums in the same order; FMA
//! rounds each multiply-add once instead of twice, so levels agree to a few
//! ulp of the sum of the magnitudes (the tests hold every level to the
//! portable one and to the f64 reference).
//!
//! The int8 kernels of [`crate::quant::QuantModel`] follow the same levels:
//! at [`Level::Avx2Fma`] their multiply-accumulate loops use AVX2 integer
//! instructions, at [`Level::Avx2Vnni`] (AVX2 plus AVX-512 VNNI) the
//! convolutions and dense layers use `vpdpbusd` and the convolutions a
//! vector output stage, and [`Level::Portable`] runs the scalar kernels
//! (the Cortex-M firmware's, and the oracle). Integer sums do not depend on
//! their order, and every output stage computes TFLM's requantisation
//! exactly, so int8 outputs are bit-identical across levels (the tests
//! check it).
//!
//! On aarch64, NEON (Advanced SIMD) is part of the architecture, so
//! [`Level::Neon`] is always available there: the f32 GEMM tiles and dense
//! blocks run on 4-lane fused multiply-adds (a drone's companion computer is
//! usually an ARM board); the int8 kernels stay scalar.
//!
//! [`cap`] lowers the level for the whole process (tests and benchmarks
//! compare levels in one run); the `portable` feature pins the portable
//! kernels at build time (CI runs the test suite that way too).

use core::sync::atomic::{AtomicU8, Ordering};

/// A set of vector instructions the kernels can use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// Plain Rust loops (auto-vectorised for the target's baseline).
    Portable = 1,
    /// x86-64 AVX2 with fused multiply-add: 8 f32 lanes per instruction
    /// (32 int8 lanes for the int8 kernels).
    Avx2Fma = 2,
    /// aarch64 NEON with fused multiply-add: 4 f32 lanes per instruction
    /// (the f32 kernels only).
    Neon = 3,
    /// [`Level::Avx2Fma`] plus AVX-512 VNNI on 256-bit registers
    /// (`vpdpbusd`, with AVX512VL: Cascade Lake, Ice Lake, Sapphire Rapids,
    /// Zen 4 and later): the int8 convolutions and dense layers sum four
    /// byte products per int32 lane in one instruction. The f32 kernels run
    /// their AVX2 + FMA code at this level.
    Avx2Vnni = 4,
}

impl Level {
    /// Every level of this architecture, lowest first.
    #[cfg(target_arch = "aarch64")]
    pub const ALL: [Level; 2] = [Level::Portable, Level::Neon];
    /// Every level of this architecture, lowest first.
    #[cfg(target_arch = "x86_64")]
    pub const ALL: [Level; 3] = [Level::Portable, Level::Avx2Fma, Level::Avx2Vnni];
    /// Every level of this architecture, lowest first.
    #[cfg(not(any(target_arch = "aarch64", target_arch = "x86_64")))]
    pub const ALL: [Level; 1] = [Level::Portable];

    /// Name for reports.
    pub fn name(self) -> &'static str {
        match self {
            Level::Portable => "portable",
            Level::Avx2Fma => "avx2+fma",
            Level::Neon => "neon",
            Level::Avx2Vnni => "avx2+vnni",
        }
    }

    fn from_u8(v: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|l| *l as u8 == v)
    }
}

/// Detected level (0 = not yet detected).
static DETECTED: AtomicU8 = AtomicU8::new(0);
/// Cap set by [`cap`] (0 = none).
static CAP: AtomicU8 = AtomicU8::new(0);

/// The best level this CPU and operating system support.
pub fn detected() -> Level {
    if let Some(l) = Level::from_u8(DETECTED.load(Ordering::Relaxed)) {
        return l;
    }
    let l = detect();
    DETECTED.store(l as u8, Ordering::Relaxed);
    l
}

/// The level the kernels use now: the detected one, lowered by [`cap`] and
/// by the `portable` feature.
pub fn active() -> Level {
    if cfg!(feature = "portable") {
        return Level::Portable;
    }
    let d = detected();
    match Level::from_u8(CAP.load(Ordering::Relaxed)) {
        Some(c) if c < d => c,
        _ => d,
    }
}

/// Use at most `level` from now on, process-wide (`None` lifts the cap);
/// returns the level then active.
pub fn cap(level: Option<Level>) -> Level {
    CAP.store(level.map_or(0, |l| l as u8), Ordering::Relaxed);
    active()
}

/// Whether kernels asked for `level` take the AVX2 (+ FMA) path: it is asked
/// for and this machine has it (always false off x86-64, where a cap of
/// [`Level::Avx2Fma`] must not select a kernel that is not compiled in).
pub(crate) fn avx2(level: Level) -> bool {
    cfg!(target_arch = "x86_64")
        && matches!(level.min(detected()), Level::Avx2Fma | Level::Avx2Vnni)
}

/// Whether int8 kernels asked for `level` take the AVX-512 VNNI dot
/// products ([`Level::Avx2Vnni`]): it is asked for and this machine has it.
#[cfg(target_arch = "x86_64")]
pub(crate) fn vnni(level: Level) -> bool {
    level.min(detected()) == Level::Avx2Vnni
}

/// Whether kernels asked for `level` take the NEON path: it is asked for
/// and this is aarch64 (always false elsewhere).
pub(crate) fn neon(level: Level) -> bool {
    cfg!(target_arch = "aarch64") && level.min(detected()) == Level::Neon
}

/// The levels this machine can run, lowest first (for tests and
/// benchmarks that compare them).
pub fn supported() -> impl Iterator<Item = Level> {
    let d = detected();
    Level::ALL.into_iter().filter(move |&l| l <= d)
}

#[cfg(target_arch = "x86_64")]
fn detect() -> Level {
    use core::arch::x86_64::{__cpuid, __cpuid_count};
    // cpuid exists on every x86-64 CPU.
    #[allow(unused_unsafe)]
    let leaf1 = unsafe { __cpuid(1) };
    let fma = leaf1.ecx & (1 << 12) != 0;
    let osxsave = leaf1.ecx & (1 << 27) != 0;
    let avx = leaf1.ecx & (1 << 28) != 0;
    if !(fma && osxsave && avx) {
        return Level::Portable;
    }
    // The operating system saves the YMM registers (XCR0 bits 1 and 2).
    if xcr0() & 0b110 != 0b110 {
        return Level::Portable;
    }
    #[allow(unused_unsafe)]
    let leaf7 = unsafe { __cpuid_count(7, 0) };
    if leaf7.ebx & (1 << 5) == 0 {
        return Level::Portable;
    }
    // AVX512F (EBX bit 16), AVX512VL (EBX bit 31) and AVX512_VNNI (ECX bit
    // 11), with the operating system saving the opmask and ZMM state (XCR0
    // bits 5, 6 and 7) that every EVEX-encoded instruction needs.
    let avx512 = leaf7.ebx & (1 << 16) != 0 && leaf7.ebx & (1 << 31) != 0;
    let vnni = leaf7.ecx & (1 << 11) != 0;
    if avx512 && vnni && xcr0() & 0b1110_0000 == 0b1110_0000 {
        Level::Avx2Vnni
    } else {
        Level::Avx2Fma
    }
}

/// XCR0, the enabled register-state components.
#[cfg(target_arch = "x86_64")]
fn xcr0() -> u64 {
    let (lo, hi): (u32, u32);
    // SAFETY: only called when CPUID reports OSXSAVE, so XGETBV exists;
    // reading XCR0 (ECX = 0) has no side effects.
    unsafe {
        core::arch::asm!("xgetbv", in("ecx") 0u32, out("eax") lo, out("edx") hi,
            options(nomem, nostack, preserves_flags));
    }
    (u64::from(hi) << 32) | u64::from(lo)
}

#[cfg(target_arch = "aarch64")]
fn detect() -> Level {
    // NEON is mandatory in AArch64 (and in every Rust aarch64 target).
    Level::Neon
}

#[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
fn detect() -> Level {
    Level::Portable
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aarch64_always_has_neon_and_x86_never() {
        #[cfg(target_arch = "aarch64")]
        {
            assert_eq!(detected(), Level::Neon);
            assert!(neon(Level::Neon) && !neon(Level::Portable) && !avx2(Level::Neon));
            // A cap at a level of another architecture selects no kernel
            // that is compiled out.
            assert!(!avx2(Level::Avx2Fma) && !neon(Level::Avx2Fma));
        }
        #[cfg(target_arch = "x86_64")]
        assert!(!neon(Level::Neon) && !supported().any(|l| l == Level::Neon));
    }

    #[test]
    fn the_cap_lowers_the_level_and_lifts() {
        let d = detected();
        assert!(supported().any(|l| l == d));
        assert_eq!(cap(Some(Level::Portable)), Level::Portable);
        let lifted = cap(None);
        assert_eq!(
            lifted,
            if cfg!(feature = "portable") {
                Level::Portable
            } else {
                d
            }
        );
    }
}
