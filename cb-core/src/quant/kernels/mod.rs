//! The int8 kernels, one per file: int8 activations, int32 accumulators and
//! TensorFlow Lite Micro's per-channel requantisation, bit for bit. No float.
//!
//! They run on sizes the int8 plan checked at load time; a slice whose length
//! disagrees with them is [`crate::Error::KernelLength`] (a bug in cb-core's
//! planning), never a panic. Each file's tests check its kernel against a
//! direct loop over TFLM's arithmetic ([`crate::quant::fixed`]), at every
//! [`crate::simd::Level`] this machine runs.
//!
//! The conv and dense kernels have a scalar version (`conv2d`, `dense_scalar`:
//! the oracle of the others), AVX2 multiply-accumulate loops (`x86.rs`) that
//! `conv2d_at` and `dense_at` pick at run time through [`crate::simd`],
//! exactly as the f32 kernels do, a VNNI convolution and dense layer (AVX-512 VNNI or AVX-VNNI)
//! (`conv2d_vnni.rs` on `x86_vnni.rs`, four positions against four channels
//! per block) with an AVX2 output stage (`x86_requant.rs`), and, with the
//! `dsp` feature on an ARM target, SXTB16 / SMLAD loops (`arm.rs`, what the
//! Cortex-M4 firmware runs) that `conv2d_at` and `dense_at` use at every
//! level. The SIMD loops compute the same int32 accumulators (integer sums
//! modulo 2^32, whatever their order), and the output stages compute
//! TFLM's requantisation, so every level gives the same int8 outputs, bit
//! for bit (`levels.rs` checks this on random layers, `x86_requant.rs` the
//! vector output stage on every edge case).

mod activation;
#[cfg(all(target_arch = "arm", feature = "dsp"))]
mod arm;
mod conv2d;
#[cfg(all(target_arch = "arm", feature = "dsp"))]
mod conv2d_dsp;
#[cfg(target_arch = "x86_64")]
mod conv2d_vnni;
mod dense;
#[cfg(test)]
mod levels;
#[cfg(any(target_arch = "x86_64", all(target_arch = "arm", feature = "dsp")))]
mod patch;
mod requant;
#[cfg(any(target_arch = "x86_64", all(target_arch = "arm", feature = "dsp")))]
mod stack_buf;
#[cfg(test)]
mod testing;
#[cfg(target_arch = "x86_64")]
mod x86;
#[cfg(target_arch = "x86_64")]
mod x86_requant;
#[cfg(target_arch = "x86_64")]
mod x86_vnni;

pub(crate) use activation::{Fused, LeakyTable, leaky_relu_layer, relu};
pub(crate) use conv2d::conv2d_at;
pub(crate) use dense::dense_at;
