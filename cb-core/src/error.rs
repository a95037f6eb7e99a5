//! The one error type of the crate, with one variant per failure, named by the
//! stage that failed (decoding the blob, validating it, or running it).

use core::fmt;

/// Which tensor of a model an error is about, so a message can name it without
/// allocating a string.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TensorSlot {
    /// The per-pixel mean of the observation normaliser.
    InputMean,
    /// The per-pixel standard deviation of the observation normaliser.
    InputStd,
    /// The weight of trunk layer `n` (a convolution or a dense layer).
    LayerWeight(u8),
    /// The bias of trunk layer `n`.
    LayerBias(u8),
    /// The weight of the compressor's mean head.
    MuWeight,
    /// The bias of the compressor's mean head.
    MuBias,
    /// The weight of the compressor's sigma head (before softplus).
    SigmaWeight,
    /// The bias of the compressor's sigma head.
    SigmaBias,
    /// The weight of the policy-logits head.
    PolicyWeight,
    /// The bias of the policy-logits head.
    PolicyBias,
    /// The weight of the value head.
    ValueWeight,
    /// The bias of the value head.
    ValueBias,
    /// int8 only: per-channel requantisation multipliers of a layer or head.
    Multiplier(Owner),
    /// int8 only: per-channel requantisation shifts of a layer or head.
    Shift(Owner),
}

/// What a requantisation tensor belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Owner {
    /// Trunk layer `i`.
    Layer(u8),
    /// Posterior mean head.
    Mu,
    /// Sigma head.
    Sigma,
    /// Policy head.
    Policy,
    /// Value head.
    Value,
}

impl fmt::Display for Owner {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Owner::Layer(i) => write!(f, "layers.{i}"),
            Owner::Mu => f.write_str("compressor.mu"),
            Owner::Sigma => f.write_str("compressor.sigma"),
            Owner::Policy => f.write_str("policy"),
            Owner::Value => f.write_str("value"),
        }
    }
}

impl fmt::Display for TensorSlot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            TensorSlot::InputMean => f.write_str("input.mean"),
            TensorSlot::InputStd => f.write_str("input.std"),
            TensorSlot::LayerWeight(i) => write!(f, "layers.{i}.weight"),
            TensorSlot::LayerBias(i) => write!(f, "layers.{i}.bias"),
            TensorSlot::MuWeight => f.write_str("compressor.mu.weight"),
            TensorSlot::MuBias => f.write_str("compressor.mu.bias"),
            TensorSlot::SigmaWeight => f.write_str("compressor.sigma.weight"),
            TensorSlot::SigmaBias => f.write_str("compressor.sigma.bias"),
            TensorSlot::PolicyWeight => f.write_str("policy.weight"),
            TensorSlot::PolicyBias => f.write_str("policy.bias"),
            TensorSlot::ValueWeight => f.write_str("value.weight"),
            TensorSlot::ValueBias => f.write_str("value.bias"),
            TensorSlot::Multiplier(o) => write!(f, "{o}.multiplier"),
            TensorSlot::Shift(o) => write!(f, "{o}.shift"),
        }
    }
}

/// Everything that can go wrong when loading or running a model.
///
/// Loading never panics and never allocates, whatever the bytes; each way a blob
/// can be malformed has its own variant, so a caller (or a test) can tell them
/// apart.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Error {
    // ---- decoding: the bytes are not a blob of a version we read ----
    /// The blob is shorter than the smallest possible blob.
    BlobTooShort {
        /// Bytes given.
        len: usize,
        /// The minimum length of any blob.
        min: usize,
    },
    /// The blob does not start with [`crate::blob::MAGIC`].
    BadMagic {
        /// The first four bytes found.
        found: [u8; 4],
    },
    /// The blob was written in a format version this build cannot read.
    UnsupportedVersion {
        /// The version found in the blob.
        found: u16,
        /// The version this build reads.
        supported: u16,
    },
    /// The CRC-32 stored at the end of the blob does not match its payload.
    ChecksumMismatch {
        /// The checksum stored in the blob.
        stored: u32,
        /// The checksum computed over the payload.
        computed: u32,
    },
    /// The payload is not a valid postcard encoding of the blob types.
    Decode(postcard::Error),
    /// The payload decoded but left bytes over before the checksum.
    TrailingBytes {
        /// Number of unused bytes.
        count: usize,
    },
    /// Encoding a blob failed (e.g. the output buffer is too small).
    Encode(postcard::Error),

    // ---- validation: the blob decodes but does not describe a runnable model ----
    /// The input shape has a zero dimension or is too large.
    InvalidInputShape,
    /// The pixel scale or the clip range is not a positive finite number.
    InvalidPreprocessing,
    /// Layer `index` cannot run on the shape that reaches it.
    InvalidLayer {
        /// Position of the layer in the trunk.
        index: u8,
        /// What is wrong, in words.
        reason: &'static str,
    },
    /// A head cannot run on the trunk's output (not flat, or a zero size).
    InvalidHead {
        /// What is wrong, in words.
        reason: &'static str,
    },
    /// The model has no head at all.
    NoHeads,
    /// The number of tensors does not match what the architecture needs.
    TensorCount {
        /// Tensors the architecture needs.
        expected: usize,
        /// Tensors in the blob.
        found: usize,
    },
    /// A tensor has the wrong name for its position.
    TensorName {
        /// The slot the tensor is in.
        slot: TensorSlot,
    },
    /// A tensor's declared shape is not the one the architecture needs.
    TensorShape {
        /// The slot the tensor is in.
        slot: TensorSlot,
    },
    /// A tensor's byte length does not match its shape.
    TensorLength {
        /// The slot the tensor is in.
        slot: TensorSlot,
        /// Bytes the shape needs.
        expected: usize,
        /// Bytes found.
        found: usize,
    },
    /// A tensor holds a NaN or an infinity.
    NonFiniteWeight {
        /// The slot the tensor is in.
        slot: TensorSlot,
        /// Position of the first bad element.
        element: usize,
    },
    /// A standard deviation of the observation normaliser is not positive.
    NonPositiveStd {
        /// Position of the first bad element.
        element: usize,
    },
    /// Sizes overflow the address space of this target.
    SizeOverflow,

    /// The blob holds a network of another precision than the loader runs
    /// (an int8 blob given to [`crate::Model`], or an f32 one to
    /// [`crate::quant::QuantModel`]).
    WrongPrecision {
        /// What the loader runs.
        expected: &'static str,
        /// What the blob holds.
        found: &'static str,
    },
    /// An int8 blob's quantisation parameters are out of range.
    InvalidQuantisation {
        /// What is wrong.
        reason: &'static str,
    },

    // ---- running ----
    /// The observation has the wrong number of elements.
    InputLength {
        /// Elements the model takes (channels x height x width).
        expected: usize,
        /// Elements given.
        found: usize,
    },
    /// The observation holds a NaN or an infinity.
    NonFiniteInput {
        /// Position of the first bad element.
        element: usize,
    },
    /// The scratch buffer is too small; see [`crate::Model::scratch_len`].
    ScratchTooSmall {
        /// Elements needed.
        needed: usize,
        /// Elements given.
        found: usize,
    },
    /// A slice inside a kernel or a forward pass has the wrong length (an
    /// index past its end, a weight or bias of the wrong size).
    ///
    /// This signals a bug in cb-core's load-time planning, not bad input:
    /// every size the forward pass uses is checked once, when the blob is
    /// validated, so no blob or observation can make a loaded model return it.
    /// A direct caller of [`crate::kernels`] gets it for arguments whose
    /// lengths disagree with each other. (Real arithmetic overflow of sizes is
    /// [`Error::SizeOverflow`]; a too-small caller scratch buffer is
    /// [`Error::ScratchTooSmall`].)
    KernelLength {
        /// Which slice, in words (e.g. `"int8 conv2d weight"`).
        what: &'static str,
    },
    /// The model has no compressor head, so it has no posterior or bonus.
    NoCompressorHead,
    /// The forward pass overflowed f32 (a NaN or infinity came out).
    NonFiniteOutput,
    /// A buffer passed to a normaliser has the wrong length.
    LengthMismatch {
        /// Elements expected.
        expected: usize,
        /// Elements given.
        found: usize,
    },
    /// A normaliser parameter (gamma, epsilon, clip) is out of range.
    InvalidParameter {
        /// Which parameter, in words.
        name: &'static str,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::BlobTooShort { len, min } => {
                write!(f, "blob is {len} bytes, shorter than the minimum {min}")
            }
            Error::BadMagic { found } => write!(f, "not a model blob: magic is {found:02x?}"),
            Error::UnsupportedVersion { found, supported } => write!(
                f,
                "blob format version {found} is not supported (this build reads versions 1 to {supported})"
            ),
            Error::ChecksumMismatch { stored, computed } => write!(
                f,
                "blob is corrupt: stored CRC-32 {stored:#010x}, computed {computed:#010x}"
            ),
            Error::Decode(e) => write!(f, "blob payload does not decode: {e}"),
            Error::TrailingBytes { count } => {
                write!(
                    f,
                    "blob payload has {count} unused bytes before the checksum"
                )
            }
            Error::Encode(e) => write!(f, "could not encode blob: {e}"),
            Error::InvalidInputShape => {
                f.write_str("input shape has a zero or too large dimension")
            }
            Error::InvalidPreprocessing => {
                f.write_str("pixel scale and clip range must be positive and finite")
            }
            Error::InvalidLayer { index, reason } => write!(f, "layer {index}: {reason}"),
            Error::InvalidHead { reason } => write!(f, "head: {reason}"),
            Error::NoHeads => f.write_str("model has no head"),
            Error::TensorCount { expected, found } => {
                write!(f, "architecture needs {expected} tensors, blob has {found}")
            }
            Error::TensorName { slot } => write!(f, "tensor in slot {slot} has the wrong name"),
            Error::TensorShape { slot } => write!(f, "tensor {slot} has the wrong shape"),
            Error::TensorLength {
                slot,
                expected,
                found,
            } => write!(
                f,
                "tensor {slot} holds {found} bytes, its shape needs {expected}"
            ),
            Error::NonFiniteWeight { slot, element } => {
                write!(f, "tensor {slot} element {element} is not finite")
            }
            Error::NonPositiveStd { element } => {
                write!(f, "input.std element {element} is not positive")
            }
            Error::SizeOverflow => f.write_str("model sizes overflow this target's address space"),
            Error::WrongPrecision { expected, found } => write!(
                f,
                "blob holds an {found} network; this loader runs {expected} networks"
            ),
            Error::InvalidQuantisation { reason } => write!(f, "quantisation: {reason}"),
            Error::InputLength { expected, found } => {
                write!(
                    f,
                    "observation has {found} elements, model takes {expected}"
                )
            }
            Error::NonFiniteInput { element } => {
                write!(f, "observation element {element} is not finite")
            }
            Error::ScratchTooSmall { needed, found } => {
                write!(f, "scratch holds {found} f32, forward pass needs {needed}")
            }
            Error::KernelLength { what } => write!(
                f,
                "internal error: {what} has the wrong length (a bug in cb-core's planning, not bad input)"
            ),
            Error::NoCompressorHead => f.write_str("model has no compressor head"),
            Error::NonFiniteOutput => f.write_str("forward pass produced a NaN or infinity"),
            Error::LengthMismatch { expected, found } => {
                write!(f, "buffer has {found} elements, expected {expected}")
            }
            Error::InvalidParameter { name } => write!(f, "parameter {name} is out of range"),
        }
    }
}

#[cfg(feature = "std")]
extern crate std;

#[cfg(feature = "std")]
impl std::error::Error for Error {}

/// Shorthand for results of this crate.
pub type Result<T> = core::result::Result<T, Error>;
