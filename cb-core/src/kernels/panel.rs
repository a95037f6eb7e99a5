//! The packed-panel geometry the GEMM ([`super::gemm`]) and its SIMD
//! register tiles share.

/// Columns per packed panel: 16 (two AVX2 registers per tile row), and 4
/// on 32-bit ARM, where a 4 x 4 tile of accumulators plus its operands fits
/// the Cortex-M4's 32 single-precision registers (a 4 x 16 tile spilled
/// every accumulator to the stack on every step). Each output still sums
/// its products in the same order, so the results are the same bits.
pub const NR: usize = if cfg!(target_arch = "arm") { 4 } else { 16 };
/// Rows of `A` processed together in a register tile.
pub(super) const MR: usize = 4;
