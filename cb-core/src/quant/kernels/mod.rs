//! The int8 kernels, one per file: int8 activations, int32 accumulators and
//! TensorFlow Lite Micro's per-channel requantisation, bit for bit. No float.
//!
//! They run on sizes the int8 plan checked at load time; a slice whose length
//! disagrees with them is [`crate::Error::KernelLength`] (a bug in cb-core's
//! planning), never a panic. Each file's tests check its kernel against a
//! direct loop over TFLM's arithmetic ([`crate::quant::fixed`]).

mod activation;
mod conv2d;
mod dense;
mod requant;
#[cfg(test)]
mod testing;

pub(crate) use activation::{leaky_relu, relu};
pub(crate) use conv2d::conv2d;
pub(crate) use dense::dense;
