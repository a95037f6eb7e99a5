//! int8 blobs store the weights of dense layers and heads `[out, in]` from
//! format version 3 (`INT8_OUT_IN_VERSION`); a version-2 int8 blob, whose
//! dense weights are `[in, out]`, still loads. Here each model is written
//! both ways, from the same quantisation, and the two must give the same
//! head outputs, bit for bit, at every kernel level.

use cb_blob::quantise::quantise;
use cb_blob::random::{random_blob, random_observation, small_compressor, tiny_compressor};
use cb_blob::upgrade::{to_version_2, upgrade};
use cb_core::blob::{Architecture, INT8_OUT_IN_VERSION, Layer, decode, encode_into, encoded_len};
use cb_core::quant::{QuantModel, QuantOutputs};
use cb_core::simd;
use rand::{Rng, SeedableRng, rngs::StdRng};

/// The tiny compressor with its dense layer widened to `out` outputs.
fn wide_dense(out: u32) -> Architecture {
    let mut arch = tiny_compressor();
    for layer in arch.layers.iter_mut() {
        if let Layer::Dense { out: o } = layer {
            *o = out;
        }
    }
    arch
}

/// `arch` with seeded random weights, quantised on `frames` random
/// observations (format version 3), and its input length.
fn quantised(arch: &Architecture, seed: u64, frames: u64) -> (Vec<u8>, usize) {
    let blob = random_blob(arch.clone(), seed).unwrap();
    let a = &arch.input;
    let len = usize::from(a.channels) * usize::from(a.height) * usize::from(a.width);
    let calib: Vec<f32> = (0..frames)
        .flat_map(|i| random_observation(len, 100 * seed + i))
        .collect();
    (quantise(&blob, &calib).unwrap().to_bytes().unwrap(), len)
}

/// The version-2 form of the version-3 int8 blob `v3` (`to_version_2`):
/// its dense weights back to `[in, out]`, at least one of them.
fn as_version_2(v3: &[u8]) -> Vec<u8> {
    assert_eq!(decode(v3).unwrap().version, INT8_OUT_IN_VERSION);
    let v2 = to_version_2(v3).unwrap();
    {
        let (old, new) = (decode(v3).unwrap(), decode(&v2).unwrap());
        assert_eq!(new.version, 2);
        let relaid = old
            .tensors
            .iter()
            .zip(&new.tensors)
            .filter(|(a, b)| a.shape != b.shape)
            .count();
        assert!(relaid > 0, "no dense weight");
    }
    v2
}

/// Every head's int8 bytes.
fn heads(out: &QuantOutputs<'_>) -> Vec<Vec<i8>> {
    [&out.mu, &out.sigma_pre, &out.policy_logits, &out.values]
        .into_iter()
        .flatten()
        .map(|t| t.q.to_vec())
        .collect()
}

#[test]
fn a_version_2_int8_blob_gives_the_version_3_outputs() {
    let mut rng = StdRng::seed_from_u64(3);
    // Heads only after convolutions (small); a dense trunk layer of 8 and of
    // 300 outputs (the latter fuses its leaky ReLU) before the heads.
    for (seed, arch) in [
        (1u64, small_compressor()),
        (2, tiny_compressor()),
        (3, wide_dense(300)),
    ] {
        let (v3, len) = quantised(&arch, seed, 16);
        let v2 = as_version_2(&v3);
        assert_ne!(v2, v3);
        assert_eq!(upgrade(&v2).unwrap(), v3);
        let (m3, m2) = (
            QuantModel::from_bytes(&v3).unwrap(),
            QuantModel::from_bytes(&v2).unwrap(),
        );
        for _ in 0..4 {
            let raw: Vec<i8> = (0..len).map(|_| rng.random()).collect();
            for level in simd::supported() {
                let mut s3 = vec![0x55i8; m3.scratch_len()];
                let mut s2 = vec![-0x33i8; m2.scratch_len()];
                let a = heads(&m3.infer_quantised_at(level, &raw, &mut s3).unwrap());
                let b = heads(&m2.infer_quantised_at(level, &raw, &mut s2).unwrap());
                assert_eq!(a.len(), 2);
                assert_eq!(a, b, "{} on {:?}", level.name(), arch.layers);
            }
        }
    }
}

#[test]
fn a_version_2_int8_blob_with_version_3_shapes_is_rejected() {
    // The layouts are told apart by the version alone, so a version-2 blob
    // whose dense weights carry the `[out, in]` shape of version 3 fails
    // the shape check (unless the layer is square) instead of running on
    // transposed weights.
    let (v3, _) = quantised(&tiny_compressor(), 9, 1);
    let mut decoded = decode(&v3).unwrap();
    decoded.version = 2;
    let mut buf = vec![0u8; encoded_len(&decoded).unwrap()];
    let n = encode_into(&decoded, &mut buf).unwrap();
    let e = QuantModel::from_bytes(&buf[..n]).unwrap_err();
    assert!(
        matches!(e, cb_core::Error::TensorShape { .. }),
        "{e:?} ({e})"
    );
}

#[test]
fn an_int8_blob_built_with_an_unknown_version_is_rejected() {
    // `decode` checks the version; a blob built in memory is checked by the
    // int8 plan, where the version decides the dense layout.
    let (v3, _) = quantised(&tiny_compressor(), 5, 1);
    for version in [0u16, 1, cb_core::blob::FORMAT_VERSION + 1] {
        let mut b = decode(&v3).unwrap();
        b.version = version;
        let e = QuantModel::from_blob(b).unwrap_err();
        match version {
            // Version 1 has no int8: the layout is `[in, out]` and the
            // `[out, in]` shapes fail.
            1 => assert!(matches!(e, cb_core::Error::TensorShape { .. }), "{e:?}"),
            _ => assert_eq!(
                e,
                cb_core::Error::UnsupportedVersion {
                    found: version,
                    supported: cb_core::blob::FORMAT_VERSION
                }
            ),
        }
    }
}

#[test]
fn the_shipped_version_2_policy_still_runs_and_upgrades_to_the_same_outputs() {
    let v2 = include_bytes!("fixtures/policy-int8-v2.cbnb");
    assert_eq!(decode(v2).unwrap().version, 2);
    let v3 = upgrade(v2).unwrap();
    assert_eq!(decode(&v3).unwrap().version, INT8_OUT_IN_VERSION);
    // And back: the version-2 file, byte for byte.
    assert_eq!(to_version_2(&v3).unwrap(), v2);
    let (m2, m3) = (
        QuantModel::from_bytes(v2).unwrap(),
        QuantModel::from_bytes(&v3).unwrap(),
    );
    let mut rng = StdRng::seed_from_u64(24);
    for _ in 0..8 {
        let raw: Vec<i8> = (0..24 * 24).map(|_| rng.random()).collect();
        for level in simd::supported() {
            let mut s2 = vec![0i8; m2.scratch_len()];
            let mut s3 = vec![0i8; m3.scratch_len()];
            let a = heads(&m2.infer_quantised_at(level, &raw, &mut s2).unwrap());
            let b = heads(&m3.infer_quantised_at(level, &raw, &mut s3).unwrap());
            assert_eq!(a.len(), 2, "policy and value heads");
            assert_eq!(a, b, "{}", level.name());
        }
    }
}
