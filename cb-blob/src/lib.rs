//! # cb-blob
//!
//! The std side of the cb-core blob format: [`OwnedBlob`] holds a model with
//! owned tensors, writes it as a blob ([`OwnedBlob::to_bytes`]) and reads one
//! back ([`OwnedBlob::from_bytes`]). The trainer's exporter, the integration
//! tests, the benchmarks and the fuzz seeds all write blobs through it, so
//! there is one writer. [`random`] builds seeded random models of a given
//! architecture, including the paper's Atari-sized compressor. [`quantise`]
//! turns an f32 model into an int8 one by post-training quantisation with
//! calibration observations. [`upgrade`] rewrites a blob of an older
//! format version as the current one. [`fileio`] holds the file and terminal
//! conventions of the project's command-line tools.
#![deny(missing_docs)]

pub mod fileio;
mod owned;
pub mod quantise;
pub mod random;
pub mod upgrade;

pub use owned::{BlobError, OwnedBlob, OwnedTensor};
pub use quantise::{QuantBlob, RawTensor};
