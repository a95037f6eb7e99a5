//! Blob bytes round trip (in memory and through a file), and the layout is
//! exactly postcard's CRC flavour.

use cb_blob::OwnedBlob;
use cb_blob::random::{atari_compressor, random_blob, small_compressor, tiny_compressor};
use cb_core::blob::{self, Blob};

#[test]
fn write_read_write_is_byte_identical() {
    for arch in [tiny_compressor(), small_compressor(), atari_compressor()] {
        let a = random_blob(arch, 11).unwrap();
        let bytes = a.to_bytes().unwrap();
        let b = OwnedBlob::from_bytes(&bytes).unwrap();
        assert_eq!(a, b);
        assert_eq!(bytes, b.to_bytes().unwrap());
    }
}

#[test]
fn postcard_crc_flavour_reads_and_writes_the_same_bytes() {
    let bytes = random_blob(tiny_compressor(), 5)
        .unwrap()
        .to_bytes()
        .unwrap();
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);
    let via_postcard: Blob<'_> = postcard::from_bytes_crc32(&bytes, crc.digest()).unwrap();
    assert_eq!(via_postcard, blob::decode(&bytes).unwrap());
    let again = postcard::to_stdvec_crc32(&via_postcard, crc.digest()).unwrap();
    assert_eq!(again, bytes);
}

#[test]
fn encoded_len_is_exact_and_a_short_buffer_is_an_error() {
    let bytes = random_blob(tiny_compressor(), 5)
        .unwrap()
        .to_bytes()
        .unwrap();
    let b = blob::decode(&bytes).unwrap();
    assert_eq!(blob::encoded_len(&b).unwrap(), bytes.len());
    let mut short = vec![0u8; bytes.len() - 1];
    assert!(blob::encode_into(&b, &mut short).is_err());
}

#[test]
fn fill_with_the_wrong_length_is_an_error() {
    let r = OwnedBlob::build(tiny_compressor(), Default::default(), |_| vec![0.0; 3]);
    assert!(r.is_err());
}

#[test]
fn blob_file_round_trip_and_a_damaged_file_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("model.cbnb");
    let blob = random_blob(small_compressor(), 2).unwrap();
    std::fs::write(&path, blob.to_bytes().unwrap()).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(OwnedBlob::from_bytes(&bytes).unwrap(), blob);
    // A file cut short by an interrupted copy.
    let cut = &bytes[..bytes.len() * 2 / 3];
    assert!(matches!(
        OwnedBlob::from_bytes(cut),
        Err(cb_blob::BlobError::Core(
            cb_core::Error::ChecksumMismatch { .. }
        ))
    ));
}
