//! The compute kernels, one per file, as plain functions over slices (the
//! TensorFlow Lite Micro "reference kernel" shape); the GEMM tiles and the
//! dense layer also have AVX2 + FMA versions (`x86.rs`) that
//! [`crate::simd`] picks at run time, with the convolution's patches packed
//! by SSE register transposes at that level (`im2col_x86.rs`), and NEON
//! ones on aarch64 (`neon.rs`). Each takes borrowed weights
//! ([`crate::blob::F32Le`]) and caller-owned buffers; none allocates.
//!
//! Shape checks happen once, at load time; the kernels still never index out of
//! bounds. A caller's scratch buffer (`col`) that is too short makes them
//! return [`crate::Error::ScratchTooSmall`]; any other slice whose length
//! disagrees with the shape or the other arguments (input, output, weight,
//! bias) is [`crate::Error::KernelLength`], which inside a loaded model means a
//! bug in cb-core's planning.

pub mod activation;
pub mod conv2d;
pub mod dense;
pub mod gemm;
#[cfg(target_arch = "x86_64")]
mod im2col_x86;
#[cfg(target_arch = "aarch64")]
mod neon;
mod panel;
#[cfg(target_arch = "arm")]
pub(crate) mod taps;
#[cfg(target_arch = "x86_64")]
mod x86;
