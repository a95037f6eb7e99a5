//! The model blob: the one serde type tree the trainer writes and the core reads.
//!
//! # Wire format, version 2
//!
//! A blob is the [postcard] encoding of [`Blob`] followed by a CRC-32 of
//! everything before it. postcard writes integers as LEB128 varints (`u16`,
//! `u32`, lengths), `f32` as 4 little-endian bytes, `Option` as a `0`/`1` byte,
//! enums as a varint variant index, and fixed arrays element by element.
//!
//! | offset | bytes | field | meaning |
//! | --- | --- | --- | --- |
//! | 0 | 4 | `magic` | `b"CBNB"` ([`MAGIC`]) |
//! | 4 | 1..3 | `version` | varint `u16`, [`FORMAT_VERSION`] |
//! | | var | `architecture` | [`Architecture`]: input shape, layers, heads |
//! | | var | `preprocess` | [`Preprocess`]: pixel scale and clip range |
//! | | var | `precision` | [`Precision`]: `0` = f32, `1` = int8 followed by its [`QuantSpec`] |
//! | | var | `tensors` | varint count, then each [`TensorRef`] |
//! | end - 4 | 4 | CRC-32 | ISO-HDLC (zlib) CRC of all bytes before it, little-endian |
//!
//! This is exactly what `postcard::to_slice_crc32` writes with
//! `crc::CRC_32_ISO_HDLC`, so any postcard implementation can read it.
//!
//! Each [`TensorRef`] is its name (varint length, then UTF-8), its shape (varint
//! rank, then varint dimensions) and its data (varint byte length, then the
//! elements, little-endian).
//!
//! Version 1 is the same without the `precision` field (always f32). It still
//! loads: [`decode`] reads it as an f32 blob.
//!
//! ## Tensor slots
//!
//! Tensors appear in this order; each must carry exactly this name and shape
//! (`C, H, W` is the input shape; `F` the length of the trunk's flat output).
//! Layouts are burn's, row-major:
//!
//! | slot | name | shape | present when |
//! | --- | --- | --- | --- |
//! | observation mean | `input.mean` | `[C, H, W]` | always |
//! | observation std | `input.std` | `[C, H, W]`, all `> 0` | always |
//! | conv weight | `layers.{i}.weight` | `[out, in, kh, kw]` (burn `Conv2d`) | layer `i` is `Conv2d` |
//! | conv bias | `layers.{i}.bias` | `[out]` | layer `i` is `Conv2d` |
//! | dense weight | `layers.{i}.weight` | `[in, out]` (burn `Linear`) | layer `i` is `Dense` |
//! | dense bias | `layers.{i}.bias` | `[out]` | layer `i` is `Dense` |
//! | mu head | `compressor.mu.weight`, `compressor.mu.bias` | `[F, K]`, `[K]` | `latent = Some(K)` |
//! | sigma head | `compressor.sigma.weight`, `compressor.sigma.bias` | `[F, K]`, `[K]` | `latent = Some(K)` |
//! | policy head | `policy.weight`, `policy.bias` | `[F, A]`, `[A]` | `policy_actions = Some(A)` |
//! | value head | `value.weight`, `value.bias` | `[F, V]`, `[V]` | `value_outputs = Some(V)` |
//!
//! Every element of every f32 tensor must be finite.
//!
//! ## int8 blobs
//!
//! The same slots in the same order and shapes, with these element types:
//! `input.mean` and `input.std` f32; every weight int8 (one byte, in
//! `[-127, 127]`); every bias int32. After each bias come two int32 tensors of
//! shape `[out]` with the per-channel [`Requant`] of that layer or head:
//! `<owner>.multiplier` and `<owner>.shift` (e.g. `layers.0.multiplier`,
//! `compressor.mu.shift`). See [`crate::quant`] for the arithmetic.
//!
//! ## Versioning promise
//!
//! The magic and the version field never move. Any change to the layout of
//! anything after the version bumps [`FORMAT_VERSION`]; a reader rejects a
//! version it does not know with [`crate::Error::UnsupportedVersion`] before it
//! reads further, and a new reader keeps reading older versions it knows.

mod arch;
mod codec;
mod precision;
mod tensor;

pub use arch::{Activation, Architecture, Heads, InputShape, Layer, MAX_LAYERS};
pub use codec::{MIN_BLOB_LEN, decode, encode_into, encoded_len};
pub use precision::{ActQuant, HeadsQuant, LayerQuant, Precision, QParams, QuantSpec, Requant};
pub use tensor::{Bytes, F32Le, MAX_RANK, TensorRef};

use serde::{Deserialize, Serialize};

/// First four bytes of every blob.
pub const MAGIC: [u8; 4] = *b"CBNB";

/// The blob format version this build writes (it also reads version 1).
pub const FORMAT_VERSION: u16 = 2;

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
