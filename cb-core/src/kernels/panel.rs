//! The packed-panel geometry the GEMM ([`super::gemm`]) and its SIMD
//! register tiles share.

/// Columns per packed panel.
pub const NR: usize = 16;
/// Rows of `A` processed together in a register tile.
pub(super) const MR: usize = 4;
