//! Turning bytes into a [`Blob`] and back, with the magic, version and checksum
//! checks in the order that gives the most useful error.

use super::format::{Blob, BlobV1, FORMAT_VERSION, MAGIC, OLDEST_FORMAT_VERSION};
use crate::crc32::crc32;
use crate::error::{Error, Result};

const CRC_LEN: usize = 4;

/// The shortest byte string that could be a blob: magic, a one-byte version and
/// the checksum.
pub const MIN_BLOB_LEN: usize = MAGIC.len() + 1 + CRC_LEN;

/// Decode a blob, borrowing its tensors from `bytes`.
///
/// Checks, in order: length, magic, format version, CRC-32, then the postcard
/// payload. It does not check that the tensors fit the architecture; that is
/// [`crate::Model::from_bytes`]'s job. Never panics, never allocates.
pub fn decode(bytes: &[u8]) -> Result<Blob<'_>> {
    if bytes.len() < MIN_BLOB_LEN {
        return Err(Error::BlobTooShort {
            len: bytes.len(),
            min: MIN_BLOB_LEN,
        });
    }
    let (magic, rest) = bytes
        .split_at_checked(MAGIC.len())
        .ok_or(Error::BlobTooShort {
            len: bytes.len(),
            min: MIN_BLOB_LEN,
        })?;
    if magic != MAGIC {
        let found = <[u8; 4]>::try_from(magic).unwrap_or_default();
        return Err(Error::BadMagic { found });
    }
    let (version, _) = postcard::take_from_bytes::<u16>(rest).map_err(Error::Decode)?;
    if !(OLDEST_FORMAT_VERSION..=FORMAT_VERSION).contains(&version) {
        return Err(Error::UnsupportedVersion {
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    let split = bytes.len().saturating_sub(CRC_LEN);
    let (payload, stored) = bytes.split_at_checked(split).ok_or(Error::BlobTooShort {
        len: bytes.len(),
        min: MIN_BLOB_LEN,
    })?;
    let stored = match *stored {
        [a, b, c, d] => u32::from_le_bytes([a, b, c, d]),
        _ => {
            return Err(Error::BlobTooShort {
                len: bytes.len(),
                min: MIN_BLOB_LEN,
            });
        }
    };
    let computed = crc32(payload);
    if stored != computed {
        return Err(Error::ChecksumMismatch { stored, computed });
    }
    let (blob, unused) = if version == 1 {
        let (v1, unused) =
            postcard::take_from_bytes::<BlobV1<'_>>(payload).map_err(Error::Decode)?;
        (Blob::from(v1), unused)
    } else {
        postcard::take_from_bytes::<Blob<'_>>(payload).map_err(Error::Decode)?
    };
    if !unused.is_empty() {
        return Err(Error::TrailingBytes {
            count: unused.len(),
        });
    }
    Ok(blob)
}

/// Number of bytes [`encode_into`] writes for `blob`.
pub fn encoded_len(blob: &Blob<'_>) -> Result<usize> {
    let payload = postcard::experimental::serialized_size(blob).map_err(Error::Encode)?;
    payload.checked_add(CRC_LEN).ok_or(Error::SizeOverflow)
}

/// Encode `blob` into `buf`, returning the number of bytes written.
///
/// Writes whatever `blob` says, including its magic and version, so tests can
/// craft bad blobs; writers should fill those from [`MAGIC`] and
/// [`FORMAT_VERSION`]. Fails with [`Error::Encode`] if `buf` is too small.
pub fn encode_into(blob: &Blob<'_>, buf: &mut [u8]) -> Result<usize> {
    let payload_len = postcard::to_slice(blob, buf).map_err(Error::Encode)?.len();
    let crc = crc32(buf.get(..payload_len).ok_or(Error::SizeOverflow)?);
    let end = payload_len
        .checked_add(CRC_LEN)
        .ok_or(Error::SizeOverflow)?;
    let tail = buf
        .get_mut(payload_len..end)
        .ok_or(Error::Encode(postcard::Error::SerializeBufferFull))?;
    tail.copy_from_slice(&crc.to_le_bytes());
    Ok(end)
}
