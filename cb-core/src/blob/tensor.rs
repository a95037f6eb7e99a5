//! Named tensors borrowed from the blob bytes, and an f32 view over them.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Highest rank of a tensor in a blob.
pub const MAX_RANK: usize = 4;

/// A tensor as stored in a blob: its name, its shape and its elements as
/// little-endian IEEE-754 f32, borrowed from the blob (never copied).
///
/// Memory layout is row-major over `shape`; see the format table in
/// [`crate::blob`] for which shape each slot has.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TensorRef<'a> {
    /// Name of the slot, e.g. `layers.0.weight` (checked on load).
    pub name: &'a str,
    /// Dimensions, outermost first.
    pub shape: heapless::Vec<u32, MAX_RANK>,
    /// Elements, 4 bytes each, little-endian.
    #[serde(borrow)]
    pub data: Bytes<'a>,
}

/// A borrowed byte string, encoded as one length-prefixed run of bytes (not as
/// a sequence of integers) and decoded without copying.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bytes<'a>(pub &'a [u8]);

impl Serialize for Bytes<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(self.0)
    }
}

impl<'de: 'a, 'a> Deserialize<'de> for Bytes<'a> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        <&'a [u8]>::deserialize(d).map(Bytes)
    }
}

/// A read-only view of little-endian f32 elements in borrowed bytes.
///
/// Elements are decoded on each read, so the bytes may sit anywhere (unaligned,
/// in flash) and are never copied to RAM.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct F32Le<'a> {
    words: &'a [[u8; 4]],
}

impl<'a> F32Le<'a> {
    /// View `bytes` as f32 elements; a trailing partial element is ignored
    /// (validation rejects such tensors before a view is made).
    pub fn new(bytes: &'a [u8]) -> Self {
        let (words, _) = bytes.as_chunks::<4>();
        Self { words }
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.words.len()
    }

    /// Whether the view is empty.
    pub fn is_empty(&self) -> bool {
        self.words.is_empty()
    }

    /// Element `i`, or `None` past the end.
    pub fn get(&self, i: usize) -> Option<f32> {
        self.words.get(i).map(|w| f32::from_le_bytes(*w))
    }

    /// The elements in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = f32> + 'a {
        self.words.iter().map(|w| f32::from_le_bytes(*w))
    }

    /// Elements `start..start + len`, or `None` if out of range.
    pub fn slice(&self, start: usize, len: usize) -> Option<F32Le<'a>> {
        let end = start.checked_add(len)?;
        self.words.get(start..end).map(|words| F32Le { words })
    }

    /// The raw little-endian words (for kernels that zip over them).
    pub fn words(&self) -> &'a [[u8; 4]] {
        self.words
    }
}
