//! The compute kernels, one per file, as plain functions over slices (the
//! TensorFlow Lite Micro "reference kernel" shape). Each takes borrowed weights
//! ([`crate::blob::F32Le`]) and caller-owned buffers; none allocates.
//!
//! Shape checks happen once, at load time; the kernels still never index out of
//! bounds: a buffer that is too short makes them return
//! [`crate::Error::ScratchTooSmall`] instead.

pub mod activation;
pub mod conv2d;
pub mod dense;
pub mod gemm;
