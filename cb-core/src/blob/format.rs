//! The blob's top-level type in wire order, its constants, and the version-1
//! form it still reads (see the format table in [`crate::blob`]).

use serde::{Deserialize, Serialize};

use super::arch::{Architecture, MAX_LAYERS};
use super::precision::Precision;
use super::tensor::TensorRef;

/// First four bytes of every blob.
pub const MAGIC: [u8; 4] = *b"CBNB";

/// The blob format version this build writes (it also reads versions 1
/// and 2).
pub const FORMAT_VERSION: u16 = 3;

/// The first format version whose int8 blobs store dense weights `[out,
/// in]` (earlier ones: `[in, out]`, as f32 blobs do).
pub const INT8_OUT_IN_VERSION: u16 = 3;

/// The oldest format version this build reads.
pub const OLDEST_FORMAT_VERSION: u16 = 1;

/// Most tensors a blob may hold: two normaliser tensors, then for each trunk
/// layer and each of the four heads a weight and a bias (and, in int8 blobs, a
/// multiplier and a shift).
pub const MAX_TENSORS: usize = 2 + 4 * (MAX_LAYERS + 4);

/// How raw observations are turned into network inputs.
///
/// Network input = `clip((x - mean) / std, -clip, clip)` per element, with `x`
/// the f32 observation, or `pixel * pixel_scale` for raw `u8` pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Preprocess {
    /// Multiplier from a raw `u8` pixel to the f32 observation the trainer saw
    /// (e.g. `1 / 255` for observations in `[0, 1]`).
    pub pixel_scale: f32,
    /// Symmetric clip range of the normalised input (RND and CB use 5).
    pub clip: f32,
}

impl Default for Preprocess {
    fn default() -> Self {
        Self {
            pixel_scale: 1.0 / 255.0,
            clip: 5.0,
        }
    }
}

/// Everything a blob holds, in wire order. See the module docs for the format.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Blob<'a> {
    /// [`MAGIC`].
    pub magic: [u8; 4],
    /// [`FORMAT_VERSION`].
    pub version: u16,
    /// Shape of the network.
    pub architecture: Architecture,
    /// Observation preprocessing.
    pub preprocess: Preprocess,
    /// f32 or int8 (with its quantisation parameters).
    pub precision: Precision,
    /// Parameters and normaliser statistics, in slot order.
    #[serde(borrow)]
    pub tensors: heapless::Vec<TensorRef<'a>, MAX_TENSORS>,
}

/// Version 1 of [`Blob`]: no precision field, always f32.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlobV1<'a> {
    /// [`MAGIC`].
    pub magic: [u8; 4],
    /// 1.
    pub version: u16,
    /// Shape of the network.
    pub architecture: Architecture,
    /// Observation preprocessing.
    pub preprocess: Preprocess,
    /// Parameters and normaliser statistics, in slot order.
    #[serde(borrow)]
    pub tensors: heapless::Vec<TensorRef<'a>, MAX_TENSORS>,
}

impl<'a> From<BlobV1<'a>> for Blob<'a> {
    fn from(b: BlobV1<'a>) -> Self {
        Blob {
            magic: b.magic,
            version: b.version,
            architecture: b.architecture,
            preprocess: b.preprocess,
            precision: Precision::F32,
            tensors: b.tensors,
        }
    }
}
