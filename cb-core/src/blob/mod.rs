//! The model blob: the one serde type tree the trainer writes and the core reads.
//!
//! # Wire format, version 3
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
//! loads: [`decode`] reads it as an f32 blob. Version 2 is version 3's
//! encoding with int8 dense weights `[in, out]` (see "int8 blobs"); it
//! still loads too.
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
//! | dense weight | `layers.{i}.weight` | `[in, out]` (burn `Linear`; int8 from version 3: `[out, in]`) | layer `i` is `Dense` |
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
//! `[-127, 127]`); every bias int32. One layout differs: from version 3
//! ([`INT8_OUT_IN_VERSION`]) the weights of dense layers and heads are
//! `[out, in]` (`[K, F]`, `[A, F]`, ...), TFLite's fully-connected layout,
//! so that each output's weights are contiguous for the int8 dot products
//! (SMLAD on the Cortex-M4, `vpdpbusd` or `maddubs` on x86). A version-2 int8 blob, whose
//! dense weights are `[in, out]`, still loads and runs on the scalar dense
//! kernel. After each bias come two int32 tensors of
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
mod format;
mod precision;
mod tensor;

pub use arch::{Activation, Architecture, Heads, InputShape, Layer, MAX_LAYERS};
pub use codec::{MIN_BLOB_LEN, decode, encode_into, encoded_len};
pub use format::{
    Blob, BlobV1, FORMAT_VERSION, INT8_OUT_IN_VERSION, MAGIC, MAX_TENSORS, OLDEST_FORMAT_VERSION,
    Preprocess,
};
pub use precision::{ActQuant, HeadsQuant, LayerQuant, Precision, QParams, QuantSpec, Requant};
pub use tensor::{Bytes, F32Le, MAX_RANK, TensorRef};
