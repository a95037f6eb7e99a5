//! Every way a blob can be malformed, each reached by a crafted blob, and every
//! runtime input error. None may panic.
//!
//! (Over 400 lines on purpose: one test per malformation, kept in one file so
//! the list of ways a blob can be wrong is complete in one place.)

use cb_blob::OwnedBlob;
use cb_blob::random::{random_blob, small_compressor, tiny_compressor};
use cb_core::blob::{self, Activation, FORMAT_VERSION, Layer, MIN_BLOB_LEN};
use cb_core::{Error, Model, TensorSlot};

fn valid() -> OwnedBlob {
    random_blob(small_compressor(), 7).unwrap()
}

fn load(b: &OwnedBlob) -> Result<(), Error> {
    let bytes = b.to_bytes_unchecked().unwrap();
    Model::from_bytes(&bytes).map(|_| ())
}

/// Re-encode a decoded blob after `edit` (with a fresh, valid checksum).
fn reencode<'a>(bytes: &'a [u8], edit: impl FnOnce(&mut blob::Blob<'a>)) -> Vec<u8> {
    let mut b = blob::decode(bytes).unwrap();
    edit(&mut b);
    let mut out = vec![0u8; blob::encoded_len(&b).unwrap()];
    let n = blob::encode_into(&b, &mut out).unwrap();
    out.truncate(n);
    out
}

#[test]
fn valid_blob_loads() {
    let bytes = valid().to_bytes().unwrap();
    assert!(Model::from_bytes(&bytes).is_ok());
}

fn tiny() -> OwnedBlob {
    random_blob(tiny_compressor(), 3).unwrap()
}

#[test]
fn every_truncation_is_an_error() {
    let bytes = tiny().to_bytes().unwrap();
    for len in 0..bytes.len() {
        let r = Model::from_bytes(&bytes[..len]);
        match r {
            Err(Error::BlobTooShort { .. }) => assert!(len < MIN_BLOB_LEN),
            Err(Error::ChecksumMismatch { .. }) | Err(Error::Decode(_)) => {
                assert!(len >= MIN_BLOB_LEN)
            }
            other => panic!("truncated to {len}: {other:?}"),
        }
    }
}

#[test]
fn wrong_magic() {
    let mut bytes = valid().to_bytes().unwrap();
    bytes[..4].copy_from_slice(b"RIFF");
    assert_eq!(
        Model::from_bytes(&bytes).unwrap_err(),
        Error::BadMagic { found: *b"RIFF" }
    );
}

#[test]
fn wrong_version_is_reported_before_the_checksum() {
    let bytes = valid().to_bytes().unwrap();
    let next = FORMAT_VERSION + 1;
    let future = reencode(&bytes, |b| b.version = next);
    assert_eq!(
        Model::from_bytes(&future).unwrap_err(),
        Error::UnsupportedVersion {
            found: next,
            supported: FORMAT_VERSION
        }
    );
    // Even with a stale checksum the version error wins: it is the more useful one.
    let mut stale = bytes.clone();
    stale[4] = 9;
    assert!(matches!(
        Model::from_bytes(&stale),
        Err(Error::UnsupportedVersion { found: 9, .. })
    ));
}

#[test]
fn every_flipped_byte_is_detected() {
    let bytes = tiny().to_bytes().unwrap();
    assert!(bytes.len() < 4000, "{} bytes", bytes.len());
    for i in 0..bytes.len() {
        let mut b = bytes.clone();
        b[i] ^= 0x5A;
        match Model::from_bytes(&b) {
            Err(Error::BadMagic { .. }) => assert!(i < 4, "byte {i}"),
            Err(Error::UnsupportedVersion { .. }) | Err(Error::Decode(_)) => {
                assert_eq!(i, 4, "byte {i}")
            }
            Err(Error::ChecksumMismatch { .. }) => assert!(i > 4, "byte {i}"),
            other => panic!("flipped byte {i}: {other:?}"),
        }
    }
}

#[test]
fn valid_checksum_over_garbage_is_a_decode_error() {
    let mut bytes = b"CBNB\x01".to_vec();
    bytes.extend_from_slice(&[0xFF; 16]);
    let crc = crc_of(&bytes);
    bytes.extend_from_slice(&crc.to_le_bytes());
    assert!(matches!(Model::from_bytes(&bytes), Err(Error::Decode(_))));
}

#[test]
fn trailing_bytes_before_the_checksum() {
    let bytes = valid().to_bytes().unwrap();
    let mut payload = bytes[..bytes.len() - 4].to_vec();
    payload.extend_from_slice(&[0, 0, 0]);
    let crc = crc_of(&payload);
    payload.extend_from_slice(&crc.to_le_bytes());
    assert_eq!(
        Model::from_bytes(&payload).unwrap_err(),
        Error::TrailingBytes { count: 3 }
    );
}

/// CRC-32/ISO-HDLC from the `crc` crate, independent of cb-core's own.
fn crc_of(bytes: &[u8]) -> u32 {
    crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(bytes)
}

#[test]
fn wrong_tensor_shape() {
    let mut b = valid();
    b.tensor_mut("layers.2.weight").unwrap().shape = vec![32, 16, 4, 3];
    assert_eq!(
        load(&b).unwrap_err(),
        Error::TensorShape {
            slot: TensorSlot::LayerWeight(2)
        }
    );
}

#[test]
fn tensor_data_shorter_than_its_shape() {
    let mut b = valid();
    b.tensor_mut("compressor.sigma.bias").unwrap().data.pop();
    assert_eq!(
        load(&b).unwrap_err(),
        Error::TensorLength {
            slot: TensorSlot::SigmaBias,
            expected: 256,
            found: 252
        }
    );
}

#[test]
fn tensor_data_not_a_whole_number_of_floats() {
    let bytes = valid().to_bytes().unwrap();
    let bad = reencode(&bytes, |b| b.tensors[3].data = blob::Bytes(&[0, 0, 0]));
    assert!(matches!(
        Model::from_bytes(&bad),
        Err(Error::TensorLength {
            slot: TensorSlot::LayerBias(0),
            found: 3,
            ..
        })
    ));
}

#[test]
fn wrong_tensor_name() {
    let mut b = valid();
    b.tensor_mut("compressor.mu.weight").unwrap().name = "mu.weight".into();
    assert_eq!(
        load(&b).unwrap_err(),
        Error::TensorName {
            slot: TensorSlot::MuWeight
        }
    );
}

#[test]
fn missing_tensor() {
    let mut b = valid();
    b.tensors.pop();
    assert_eq!(
        load(&b).unwrap_err(),
        Error::TensorCount {
            expected: 12,
            found: 11
        }
    );
}

#[test]
fn nan_weight() {
    let mut b = valid();
    b.tensor_mut("layers.4.weight").unwrap().data[17] = f32::NAN;
    assert_eq!(
        load(&b).unwrap_err(),
        Error::NonFiniteWeight {
            slot: TensorSlot::LayerWeight(4),
            element: 17
        }
    );
    let mut b = valid();
    b.tensor_mut("input.mean").unwrap().data[0] = f32::INFINITY;
    assert_eq!(
        load(&b).unwrap_err(),
        Error::NonFiniteWeight {
            slot: TensorSlot::InputMean,
            element: 0
        }
    );
}

#[test]
fn zero_std() {
    let mut b = valid();
    b.tensor_mut("input.std").unwrap().data[5] = 0.0;
    assert_eq!(load(&b).unwrap_err(), Error::NonPositiveStd { element: 5 });
}

#[test]
fn bad_preprocessing() {
    for (scale, clip) in [
        (0.0, 5.0),
        (f32::NAN, 5.0),
        (1.0, -1.0),
        (1.0, f32::INFINITY),
    ] {
        let mut b = valid();
        b.preprocess.pixel_scale = scale;
        b.preprocess.clip = clip;
        assert_eq!(load(&b).unwrap_err(), Error::InvalidPreprocessing);
    }
}

#[test]
fn zero_input_dimension() {
    let mut b = valid();
    b.architecture.input.height = 0;
    assert_eq!(load(&b).unwrap_err(), Error::InvalidInputShape);
}

#[test]
fn kernel_larger_than_the_input() {
    let mut b = valid();
    b.architecture.layers[4] = Layer::Conv2d {
        out_channels: 32,
        kernel: [12, 12],
        stride: [1, 1],
        padding: [0, 0],
    };
    assert!(matches!(
        load(&b),
        Err(Error::InvalidLayer { index: 4, .. })
    ));
}

#[test]
fn zero_stride() {
    let mut b = valid();
    b.architecture.layers[0] = Layer::Conv2d {
        out_channels: 16,
        kernel: [4, 4],
        stride: [0, 2],
        padding: [0, 0],
    };
    assert!(matches!(
        load(&b),
        Err(Error::InvalidLayer { index: 0, .. })
    ));
}

#[test]
fn dense_before_flatten_and_conv_after_flatten() {
    let mut b = valid();
    b.architecture.layers[6] = Layer::Dense { out: 8 };
    assert!(matches!(
        load(&b),
        Err(Error::InvalidLayer { index: 6, .. })
    ));
    let mut b = valid();
    b.architecture.layers.insert(1, Layer::Flatten).unwrap();
    assert!(matches!(
        load(&b),
        Err(Error::InvalidLayer { index: 3, .. })
    ));
}

#[test]
fn nan_leaky_slope() {
    let mut b = valid();
    b.architecture.layers[1] = Layer::Activation(Activation::LeakyRelu { slope: f32::NAN });
    assert!(matches!(
        load(&b),
        Err(Error::InvalidLayer { index: 1, .. })
    ));
}

#[test]
fn heads_on_an_unflattened_trunk() {
    let mut b = valid();
    b.architecture.layers.pop();
    assert!(matches!(load(&b), Err(Error::InvalidHead { .. })));
}

#[test]
fn no_heads_and_zero_latent() {
    let mut b = valid();
    b.architecture.heads.latent = None;
    assert_eq!(load(&b).unwrap_err(), Error::NoHeads);
    let mut b = valid();
    b.architecture.heads.latent = Some(0);
    assert!(matches!(load(&b), Err(Error::InvalidHead { .. })));
}

#[test]
fn too_many_layers_is_a_decode_error() {
    let bytes = valid().to_bytes().unwrap();
    // Rewrite the layer count varint (after magic, version and the input shape)
    // to 17, one more than a blob may hold: heapless refuses it while decoding.
    let b = blob::decode(&bytes).unwrap();
    let head = postcard::to_allocvec(&(b.magic, b.version, b.architecture.input)).unwrap();
    let mut bad = bytes[..bytes.len() - 4].to_vec();
    bad[head.len()] = 17;
    let crc = crc_of(&bad);
    bad.extend_from_slice(&crc.to_le_bytes());
    assert!(matches!(Model::from_bytes(&bad), Err(Error::Decode(_))));
}

// ---- runtime input errors ----

fn small_model_bytes() -> Vec<u8> {
    valid().to_bytes().unwrap()
}

#[test]
fn wrong_observation_length() {
    let bytes = small_model_bytes();
    let model = Model::from_bytes(&bytes).unwrap();
    let mut scratch = vec![0.0; model.scratch_len()];
    assert_eq!(
        model
            .posterior(&[0.0f32; 100][..], &mut scratch)
            .unwrap_err(),
        Error::InputLength {
            expected: 42 * 42,
            found: 100
        }
    );
    assert_eq!(
        model
            .posterior(&[0u8; 42 * 42 + 1][..], &mut scratch)
            .unwrap_err(),
        Error::InputLength {
            expected: 42 * 42,
            found: 42 * 42 + 1
        }
    );
}

#[test]
fn nan_and_infinite_pixels() {
    let bytes = small_model_bytes();
    let model = Model::from_bytes(&bytes).unwrap();
    let mut scratch = vec![0.0; model.scratch_len()];
    let mut obs = vec![0.5f32; 42 * 42];
    obs[100] = f32::NAN;
    assert_eq!(
        model.posterior(&obs[..], &mut scratch).unwrap_err(),
        Error::NonFiniteInput { element: 100 }
    );
    obs[100] = 0.5;
    obs[3] = f32::NEG_INFINITY;
    assert_eq!(
        model.posterior(&obs[..], &mut scratch).unwrap_err(),
        Error::NonFiniteInput { element: 3 }
    );
}

#[test]
fn short_scratch() {
    let bytes = small_model_bytes();
    let model = Model::from_bytes(&bytes).unwrap();
    let mut scratch = vec![0.0; model.scratch_len() - 1];
    assert_eq!(
        model
            .posterior(&[0u8; 42 * 42][..], &mut scratch)
            .unwrap_err(),
        Error::ScratchTooSmall {
            needed: model.scratch_len(),
            found: model.scratch_len() - 1
        }
    );
}

#[test]
fn overflowing_weights_give_a_non_finite_output_error() {
    let mut b = valid();
    for x in &mut b.tensor_mut("compressor.mu.weight").unwrap().data {
        *x = 3e38;
    }
    let bytes = b.to_bytes().unwrap();
    let model = Model::from_bytes(&bytes).unwrap();
    let mut scratch = vec![0.0; model.scratch_len()];
    assert_eq!(
        model
            .posterior(&[200u8; 42 * 42][..], &mut scratch)
            .unwrap_err(),
        Error::NonFiniteOutput
    );
}
