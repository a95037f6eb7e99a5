//! `Model::bonuses` (a batch of observations) against one `Model::posterior`
//! call per observation: the same bits, at every kernel level, for f32
//! observations and u8 pixels, on the benchmark compressors and on random
//! architectures; and its errors.

mod common;

use cb_blob::random::{random_blob, random_observation, small_compressor, tiny_compressor};
use cb_core::{Error, Model};
use common::{Limits, random_arch};
use rand::{SeedableRng, rngs::StdRng};

/// `simd::cap` is process-wide and the tests of a file run on parallel
/// threads: the ones that set it take this lock.
static LEVEL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The bonuses of `n` random observations both ways at every level.
fn check(model: &Model<'_>, n: usize, seed: u64) {
    let _level = LEVEL.lock().unwrap_or_else(|e| e.into_inner());
    let len = model.input_len();
    let obs = random_observation(n * len, seed);
    let pixels: Vec<u8> = obs.iter().map(|&x| (x * 255.0) as u8).collect();
    let mut one = vec![0.0f32; model.scratch_len()];
    let mut scratch = vec![0.0f32; model.batch_scratch_len(n)];
    for level in cb_core::simd::supported() {
        cb_core::simd::cap(Some(level));
        let single: Vec<f32> = obs
            .chunks_exact(len)
            .map(|o| model.posterior(o, &mut one).unwrap().bonus)
            .collect();
        let single_px: Vec<f32> = pixels
            .chunks_exact(len)
            .map(|o| model.posterior(o, &mut one).unwrap().bonus)
            .collect();
        let mut batch = vec![f32::NAN; n];
        model.bonuses(&obs, &mut scratch, &mut batch).unwrap();
        let mut batch_px = vec![f32::NAN; n];
        model.bonuses(&pixels, &mut scratch, &mut batch_px).unwrap();
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&batch), bits(&single), "{level:?}, n = {n}");
        assert_eq!(
            bits(&batch_px),
            bits(&single_px),
            "{level:?}, n = {n}, pixels"
        );
    }
    cb_core::simd::cap(None);
}

#[test]
fn a_batch_is_the_single_passes_bit_for_bit() {
    for (arch, seed) in [(tiny_compressor(), 3), (small_compressor(), 4)] {
        let bytes = random_blob(arch, seed).unwrap().to_bytes().unwrap();
        let model = Model::from_bytes(&bytes).unwrap();
        // 0, 1, and sizes around the heads' row blocks.
        for n in [0, 1, 2, 5, 17] {
            check(&model, n, seed + n as u64);
        }
    }
}

#[test]
fn random_architectures_batch_bit_for_bit() {
    let mut rng = StdRng::seed_from_u64(29);
    let limits = Limits {
        channels: 3,
        side: 12,
        conv_out: 8,
        dense_out: 300,
        latent: 40,
    };
    for case in 0..40 {
        let arch = random_arch(&mut rng, &limits);
        if arch.heads.latent.is_none() {
            continue;
        }
        let bytes = random_blob(arch, case).unwrap().to_bytes().unwrap();
        let model = Model::from_bytes(&bytes).unwrap();
        check(&model, 1 + case as usize % 6, case);
    }
}

#[test]
fn wrong_lengths_and_short_scratch_are_errors() {
    let bytes = random_blob(tiny_compressor(), 1)
        .unwrap()
        .to_bytes()
        .unwrap();
    let model = Model::from_bytes(&bytes).unwrap();
    let len = model.input_len();
    let obs = random_observation(3 * len, 1);
    let mut scratch = vec![0.0f32; model.batch_scratch_len(3)];
    let mut out = [0.0f32; 3];
    assert_eq!(
        model.bonuses(&obs[..3 * len - 1], &mut scratch, &mut out),
        Err(Error::InputLength {
            expected: 3 * len,
            found: 3 * len - 1
        })
    );
    assert_eq!(
        model.bonuses(&obs, &mut scratch, &mut out[..2]),
        Err(Error::InputLength {
            expected: 2 * len,
            found: 3 * len
        })
    );
    let short = model.batch_scratch_len(3) - 1;
    assert_eq!(
        model.bonuses(&obs, &mut scratch[..short], &mut out),
        Err(Error::ScratchTooSmall {
            needed: short + 1,
            found: short
        })
    );
    let mut bad = obs.clone();
    bad[len + 2] = f32::NAN;
    assert!(matches!(
        model.bonuses(&bad, &mut scratch, &mut out),
        Err(Error::NonFiniteInput { .. })
    ));
    assert_eq!(model.batch_scratch_len(usize::MAX), usize::MAX);
}
