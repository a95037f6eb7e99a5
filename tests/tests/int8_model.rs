//! int8 models against the f32 models they were quantised from: the network
//! outputs, both int8 bonus paths, blob round trips, versions and bad int8
//! blobs.

use cb_blob::quantise::{QuantBlob, quantise};
use cb_blob::random::{random_blob, random_observation, small_compressor, tiny_compressor};
use cb_core::Error;
use cb_core::Model;
use cb_core::quant::QuantModel;

fn spearman(a: &[f64], b: &[f64]) -> f64 {
    fn ranks(v: &[f64]) -> Vec<f64> {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&x, &y| v[x].total_cmp(&v[y]));
        let mut r = vec![0.0; v.len()];
        for (rank, &i) in idx.iter().enumerate() {
            r[i] = rank as f64;
        }
        r
    }
    let (ra, rb) = (ranks(a), ranks(b));
    let n = a.len() as f64;
    let m = (n - 1.0) / 2.0;
    let cov: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - m) * (y - m)).sum();
    let var: f64 = ra.iter().map(|x| (x - m).powi(2)).sum();
    cov / var
}

/// A random f32 model, its int8 version calibrated on 200 observations, and
/// 300 held-out observations.
fn pair(arch: cb_core::blob::Architecture, seed: u64) -> (Vec<u8>, QuantBlob, Vec<Vec<f32>>) {
    let blob = random_blob(arch, seed).unwrap();
    let len = {
        let b = blob.to_bytes().unwrap();
        Model::from_bytes(&b).unwrap().input_len()
    };
    let calib: Vec<f32> = (0..200)
        .flat_map(|i| random_observation(len, seed * 1000 + i))
        .collect();
    let q = quantise(&blob, &calib).unwrap();
    let held: Vec<Vec<f32>> = (0..300)
        .map(|i| random_observation(len, seed * 1000 + 500 + i))
        .collect();
    (blob.to_bytes().unwrap(), q, held)
}

#[test]
fn int8_bonus_tracks_f32_and_fixed_point_tracks_dequantised() {
    for (arch, seed) in [(tiny_compressor(), 1u64), (small_compressor(), 2)] {
        let (f32_bytes, q, held) = pair(arch, seed);
        let q_bytes = q.to_bytes().unwrap();
        let fm = Model::from_bytes(&f32_bytes).unwrap();
        let qm = QuantModel::from_bytes(&q_bytes).unwrap();
        let mut fs = vec![0.0f32; fm.scratch_len()];
        let mut qs = vec![0i8; qm.scratch_len()];
        let (mut f, mut d, mut x) = (Vec::new(), Vec::new(), Vec::new());
        for obs in &held {
            f.push(f64::from(fm.posterior(&obs[..], &mut fs).unwrap().bonus));
            d.push(f64::from(qm.bonus_f32(&obs[..], &mut qs).unwrap()));
            x.push(f64::from(
                qm.bonus_fixed(&obs[..], &mut qs).unwrap().to_f32(),
            ));
        }
        let rho = spearman(&f, &d);
        let worst_rel = f
            .iter()
            .zip(&d)
            .map(|(a, b)| (a - b).abs() / a.abs().max(1.0))
            .fold(0.0, f64::max);
        let fixed_rel = d
            .iter()
            .zip(&x)
            .map(|(a, b)| (a - b).abs() / a.abs().max(1.0))
            .fold(0.0, f64::max);
        println!(
            "seed {seed}: rho {rho:.4}, int8 vs f32 worst rel {worst_rel:.4}, fixed vs dequant worst rel {fixed_rel:.2e}"
        );
        assert!(rho > 0.9, "rank correlation {rho}");
        assert!(worst_rel < 0.1, "int8 bonus off by {worst_rel}");
        assert!(fixed_rel < 0.01, "fixed-point bonus off by {fixed_rel}");
        // The int8 blob is at most 30% of the f32 one, once weights dominate
        // (the tiny model is mostly normaliser statistics, which stay f32).
        if fm.params() > 10_000 {
            assert!(
                q_bytes.len() * 10 <= f32_bytes.len() * 3,
                "{} vs {}",
                q_bytes.len(),
                f32_bytes.len()
            );
        }
    }
}

fn int8_tiny() -> QuantBlob {
    pair(tiny_compressor(), 7).1
}

#[test]
fn precisions_are_not_mixed_up() {
    let (f32_bytes, q, _) = pair(tiny_compressor(), 3);
    let q_bytes = q.to_bytes().unwrap();
    assert!(matches!(
        Model::from_bytes(&q_bytes),
        Err(Error::WrongPrecision {
            expected: "f32",
            found: "int8"
        })
    ));
    assert!(matches!(
        QuantModel::from_bytes(&f32_bytes),
        Err(Error::WrongPrecision {
            expected: "int8",
            found: "f32"
        })
    ));
}

#[test]
fn version_1_blobs_still_load_as_f32() {
    let blob = random_blob(tiny_compressor(), 4).unwrap();
    let v2 = blob.to_bytes().unwrap();
    let b = cb_core::blob::decode(&v2).unwrap();
    let v1 = cb_core::blob::BlobV1 {
        magic: b.magic,
        version: 1,
        architecture: b.architecture.clone(),
        preprocess: b.preprocess,
        tensors: b.tensors.clone(),
    };
    let bytes =
        postcard::to_stdvec_crc32(&v1, crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).digest())
            .unwrap();
    let old = Model::from_bytes(&bytes).unwrap();
    let new = Model::from_bytes(&v2).unwrap();
    let obs = random_observation(old.input_len(), 9);
    let mut s1 = vec![0.0f32; old.scratch_len()];
    let mut s2 = vec![0.0f32; new.scratch_len()];
    assert_eq!(
        old.posterior(&obs[..], &mut s1).unwrap().bonus,
        new.posterior(&obs[..], &mut s2).unwrap().bonus
    );
}

#[test]
fn int8_blobs_round_trip_and_every_flipped_byte_is_caught() {
    let bytes = int8_tiny().to_bytes().unwrap();
    assert_eq!(
        int8_tiny().to_bytes().unwrap(),
        bytes,
        "quantisation is deterministic"
    );
    for i in 0..bytes.len() {
        let mut b = bytes.clone();
        b[i] ^= 0x21;
        assert!(
            QuantModel::from_bytes(&b).is_err(),
            "flipped byte {i} loaded"
        );
    }
    for n in 0..bytes.len() {
        assert!(QuantModel::from_bytes(&bytes[..n]).is_err());
    }
}

fn rejects(edit: impl FnOnce(&mut QuantBlob), want: fn(&Error) -> bool) {
    let mut q = int8_tiny();
    edit(&mut q);
    let bytes = q.to_bytes_unchecked().unwrap();
    let e = QuantModel::from_bytes(&bytes).unwrap_err();
    assert!(want(&e), "unexpected error {e:?}");
}

#[test]
fn bad_int8_blobs_get_typed_errors() {
    let quant = |e: &Error| matches!(e, Error::InvalidQuantisation { .. });
    rejects(|q| q.spec.input.scale = 0.0, quant);
    rejects(|q| q.spec.input.scale = f32::NAN, quant);
    rejects(|q| q.spec.input.zero_point = 128, quant);
    rejects(|q| q.spec.heads.mu = None, quant);
    rejects(
        |q| {
            q.spec.layers.pop();
        },
        quant,
    );
    rejects(
        |q| q.spec.layers[0].act = q.spec.layers[1].act,
        |e| matches!(e, Error::InvalidQuantisation { .. }),
    );
    // A weight of -128 breaks TFLM's symmetric range.
    rejects(
        |q| q.tensor_mut("layers.0.weight").unwrap().bytes[0] = 0x80,
        quant,
    );
    // A multiplier below 2^30 is not normalised.
    rejects(
        |q| {
            q.tensor_mut("layers.0.multiplier").unwrap().bytes[..4]
                .copy_from_slice(&5i32.to_le_bytes())
        },
        quant,
    );
    rejects(
        |q| {
            q.tensor_mut("compressor.mu.shift").unwrap().bytes[..4]
                .copy_from_slice(&40i32.to_le_bytes())
        },
        quant,
    );
    rejects(
        |q| {
            q.tensors.pop();
        },
        |e| matches!(e, Error::TensorCount { .. }),
    );
    rejects(
        |q| {
            q.tensor_mut("layers.0.bias")
                .unwrap()
                .bytes
                .pop()
                .map(|_| ())
                .unwrap()
        },
        |e| matches!(e, Error::TensorLength { .. }),
    );
    rejects(
        |q| q.tensor_mut("layers.0.shift").unwrap().name = "layers.0.multiplier".into(),
        |e| matches!(e, Error::TensorName { .. }),
    );
    // Runtime: wrong input length, NaN pixels, short scratch.
    let bytes = int8_tiny().to_bytes().unwrap();
    let m = QuantModel::from_bytes(&bytes).unwrap();
    let mut s = vec![0i8; m.scratch_len()];
    let short = vec![0.5f32; m.input_len() - 1];
    assert!(matches!(
        m.infer(&short[..], &mut s),
        Err(Error::InputLength { .. })
    ));
    let mut nan = vec![0.5f32; m.input_len()];
    nan[3] = f32::NAN;
    assert!(matches!(
        m.infer(&nan[..], &mut s),
        Err(Error::NonFiniteInput { element: 3 })
    ));
    let ok = vec![0.5f32; m.input_len()];
    let mut small = vec![0i8; m.scratch_len() - 1];
    assert!(matches!(
        m.infer(&ok[..], &mut small),
        Err(Error::ScratchTooSmall { .. })
    ));
    assert!(matches!(
        m.infer_quantised(&[0i8; 3], &mut s),
        Err(Error::InputLength { .. })
    ));
}

#[test]
fn quantised_input_path_equals_the_float_input_path() {
    let bytes = int8_tiny().to_bytes().unwrap();
    let m = QuantModel::from_bytes(&bytes).unwrap();
    let obs = random_observation(m.input_len(), 11);
    let mut s = vec![0i8; m.scratch_len()];
    let a = m.bonus_fixed(&obs[..], &mut s).unwrap();
    let out = m.infer(&obs[..], &mut s).unwrap();
    let mu: Vec<i8> = out.mu.unwrap().q.to_vec();
    // Re-quantise the input by hand and run the integer-only entry point.
    let n = m.normaliser();
    let mut norm = vec![0.0f32; m.input_len()];
    n.normalise_f32(&obs, &mut norm).unwrap();
    let p = m.input_params();
    let q: Vec<i8> = norm
        .iter()
        .map(|x| {
            (x / p.scale + p.zero_point as f32)
                .round()
                .clamp(-128.0, 127.0) as i8
        })
        .collect();
    let b = m.bonus_fixed_quantised(&q, &mut s).unwrap();
    assert_eq!(a, b);
    let out2 = m.infer_quantised(&q, &mut s).unwrap();
    assert_eq!(out2.mu.unwrap().q, &mu[..]);
}
