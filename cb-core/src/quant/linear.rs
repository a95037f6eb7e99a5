//! The int8 arithmetic of one convolution, dense layer or head as the kernels
//! take it: int8 weights, int32 biases and per-channel requantisation, all
//! borrowed from the blob bytes, and the two zero points around it.

/// Little-endian i32 elements borrowed from the blob (int8 blobs store biases,
/// multipliers and shifts this way); decoded on each read, never copied.
#[derive(Debug, Clone, Copy)]
pub(crate) struct I32Le<'a>(&'a [[u8; 4]]);

impl<'a> I32Le<'a> {
    /// View `bytes` as i32 elements; a trailing partial element is ignored
    /// (validation rejects such tensors before a view is made).
    pub fn new(bytes: &'a [u8]) -> Self {
        Self(bytes.as_chunks::<4>().0)
    }

    /// Element `i`, or `None` past the end.
    pub fn get(&self, i: usize) -> Option<i32> {
        self.0.get(i).map(|w| i32::from_le_bytes(*w))
    }

    /// The elements in order.
    pub fn iter(&self) -> impl Iterator<Item = i32> + '_ {
        self.0.iter().map(|w| i32::from_le_bytes(*w))
    }
}

/// The int8 arithmetic of one conv or dense layer or head.
#[derive(Debug, Clone, Copy)]
pub(crate) struct QLinear<'a> {
    /// int8 weights as bytes: a convolution's `[out, in, kh, kw]`, a dense
    /// weight `[out, in]` (format version 3 on) or `[in, out]` (version 2;
    /// see [`DenseLayout`]).
    pub weight: &'a [u8],
    /// One int32 bias per output channel, on the accumulator's scale.
    pub bias: I32Le<'a>,
    /// One requantisation multiplier per output channel.
    pub multiplier: I32Le<'a>,
    /// One requantisation shift per output channel.
    pub shift: I32Le<'a>,
    /// Zero point of the input activation.
    pub in_zp: i32,
    /// Zero point of the output activation.
    pub out_zp: i32,
}

/// How an int8 blob lays out the weights of its dense layers and heads
/// (see the int8 section of [`crate::blob`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum DenseLayout {
    /// `[out, in]`, from format version 3 on: each output's weights
    /// contiguous, as every kernel level's dot products read them.
    OutIn,
    /// `[in, out]`, format version 2: run by the scalar kernel only.
    InOut,
}
