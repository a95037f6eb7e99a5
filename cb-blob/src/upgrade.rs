//! Rewrite a blob of an older format version as the current one, keeping
//! every number: cb-core still reads versions 1 and 2, but a version-2 int8
//! blob (dense weights `[in, out]`) runs its dense layers on the scalar
//! kernel only; upgraded, they run the SIMD ones, with the same outputs.
//! [`to_version_2`] goes the other way, for readers that know no later
//! version.

use cb_core::blob::{
    self, Blob, Bytes, FORMAT_VERSION, INT8_OUT_IN_VERSION, MAX_RANK, Precision, TensorRef,
};

use crate::BlobError;

/// The `cols x rows` transpose of a row-major `rows x cols` matrix of
/// one-byte elements: element `(c, r)` of the result is `data[r * cols +
/// c]`. `data` must hold `rows * cols` bytes (the rest is ignored, a short
/// one gives a short result).
pub fn transposed(data: &[u8], rows: usize, cols: usize) -> Vec<u8> {
    (0..cols)
        .flat_map(|c| (0..rows).filter_map(move |r| data.get(r * cols + c).copied()))
        .collect()
}

/// `bytes` (any version cb-core reads) re-encoded at [`FORMAT_VERSION`]:
/// the same architecture, preprocessing, precision and tensors, with the
/// dense weights of an int8 blob older than [`INT8_OUT_IN_VERSION`]
/// transposed from `[in, out]` to `[out, in]`. A current blob comes back
/// unchanged. The result is checked by cb-core's loader (as f32 or int8)
/// before it is returned.
pub fn upgrade(bytes: &[u8]) -> Result<Vec<u8>, BlobError> {
    let old = blob::decode(bytes)?;
    if old.version == FORMAT_VERSION {
        check(bytes, &old.precision)?;
        return Ok(bytes.to_vec());
    }
    let transpose = old.version < INT8_OUT_IN_VERSION;
    rewrite(&old, FORMAT_VERSION, transpose)
}

/// `bytes` (any version cb-core reads) as format version 2 wrote it, for a
/// reader that knows no later version (firmware built before version 3):
/// an int8 blob's dense weights back to `[in, out]`. Checked by cb-core's
/// loader, as [`upgrade`]'s result is.
pub fn to_version_2(bytes: &[u8]) -> Result<Vec<u8>, BlobError> {
    let old = blob::decode(bytes)?;
    let transpose = old.version >= INT8_OUT_IN_VERSION;
    rewrite(&old, 2, transpose)
}

/// `old` encoded with `version`, every int8 dense weight (the rank-2
/// `.weight` slots: dense layers' and heads') transposed if `transpose`
/// (`[in, out]` and `[out, in]` swap by the same transpose), then checked by
/// cb-core's loader.
fn rewrite(old: &Blob<'_>, version: u16, transpose: bool) -> Result<Vec<u8>, BlobError> {
    let int8 = matches!(old.precision, Precision::Int8(_));
    // The transposed copies, owned here and borrowed by the new blob.
    let mut copies: Vec<Option<(Vec<u8>, [u32; 2])>> = Vec::new();
    for (index, t) in old.tensors.iter().enumerate() {
        copies.push(match t.shape[..] {
            [rows, cols] if int8 && transpose && t.name.ends_with(".weight") => {
                let (n, m) = (rows as usize, cols as usize);
                if Some(t.data.0.len()) != n.checked_mul(m) {
                    return Err(BlobError::Tensor {
                        index,
                        name: t.name.into(),
                        reason: "an int8 dense weight's length is not its shape's",
                    });
                }
                Some((transposed(t.data.0, n, m), [cols, rows]))
            }
            _ => None,
        });
    }
    let mut tensors = heapless::Vec::new();
    for (index, (t, new)) in old.tensors.iter().zip(&copies).enumerate() {
        let t = match new {
            Some((bytes, shape)) => TensorRef {
                name: t.name,
                shape: heapless::Vec::<u32, MAX_RANK>::from_slice(shape).map_err(|_| {
                    BlobError::Tensor {
                        index,
                        name: t.name.into(),
                        reason: "more than 4 dimensions",
                    }
                })?,
                data: Bytes(bytes),
            },
            None => t.clone(),
        };
        tensors.push(t).map_err(|t| BlobError::Tensor {
            index,
            name: t.name.into(),
            reason: "more tensors than a blob can hold",
        })?;
    }
    let new = Blob {
        version,
        tensors,
        ..old.clone()
    };
    let mut buf = vec![0u8; blob::encoded_len(&new)?];
    let n = blob::encode_into(&new, &mut buf)?;
    buf.truncate(n);
    check(&buf, &new.precision)?;
    Ok(buf)
}

/// cb-core's loader of `precision` on `bytes`.
fn check(bytes: &[u8], precision: &Precision) -> Result<(), BlobError> {
    match precision {
        Precision::F32 => drop(cb_core::Model::from_bytes(bytes)?),
        Precision::Int8(_) => drop(cb_core::quant::QuantModel::from_bytes(bytes)?),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quantise::quantise;
    use crate::random::{random_blob, random_observation, tiny_compressor};

    /// The tiny compressor's f32 blob and its version-3 int8 quantisation.
    fn blobs() -> (Vec<u8>, Vec<u8>) {
        let f32 = random_blob(tiny_compressor(), 4).unwrap();
        let calib: Vec<f32> = (0..8).flat_map(|i| random_observation(64, i)).collect();
        let int8 = quantise(&f32, &calib).unwrap().to_bytes().unwrap();
        (f32.to_bytes().unwrap(), int8)
    }

    #[test]
    fn a_version_2_int8_blob_upgrades_to_the_quantisers_bytes() {
        let (_, v3) = blobs();
        let v2 = to_version_2(&v3).unwrap();
        assert_ne!(v2, v3);
        assert_eq!(upgrade(&v2).unwrap(), v3);
        // Already version 2: only re-encoded, the same bytes.
        assert_eq!(to_version_2(&v2).unwrap(), v2);
        // A current blob is returned as it is.
        assert_eq!(upgrade(&v3).unwrap(), v3);
    }

    #[test]
    fn an_older_f32_blob_keeps_its_tensors() {
        let (f32, _) = blobs();
        let v2 = to_version_2(&f32).unwrap();
        assert_ne!(v2, f32);
        assert_eq!(upgrade(&v2).unwrap(), f32);
    }

    #[test]
    fn a_version_1_blob_upgrades_to_the_current_bytes() {
        // Version 1 had no precision field (always f32): written here as
        // postcard's CRC flavour wrote it.
        let (f32, _) = blobs();
        let b = blob::decode(&f32).unwrap();
        let v1 = blob::BlobV1 {
            magic: b.magic,
            version: 1,
            architecture: b.architecture.clone(),
            preprocess: b.preprocess,
            tensors: b.tensors.clone(),
        };
        let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);
        let v1 = postcard::to_stdvec_crc32(&v1, crc.digest()).unwrap();
        assert_eq!(blob::decode(&v1).unwrap().version, 1);
        assert_eq!(upgrade(&v1).unwrap(), f32);
    }

    #[test]
    fn transposing_twice_gives_the_matrix_back() {
        let m: Vec<u8> = (0..12).collect();
        let t = transposed(&m, 3, 4);
        assert_eq!(t, [0, 4, 8, 1, 5, 9, 2, 6, 10, 3, 7, 11]);
        assert_eq!(transposed(&t, 4, 3), m);
    }

    #[test]
    fn a_broken_blob_is_an_error() {
        let (_, v3) = blobs();
        let mut v2 = to_version_2(&v3).unwrap();
        let last = v2.len() - 1;
        v2[last] ^= 1;
        assert!(matches!(
            upgrade(&v2),
            Err(BlobError::Core(cb_core::Error::ChecksumMismatch { .. }))
        ));
    }
}
