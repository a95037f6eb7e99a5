//! `cb-train export --precision int8`: post-training quantisation of a
//! checkpoint with calibration images the trainer saw, and the accuracy
//! report of the int8 bonus against the f32 one on held-out images.

use std::path::Path;

use serde::Serialize;

use crate::data::idx;
use crate::error::TrainError;
use crate::stats::spearman;

/// What an int8 export measured.
#[derive(Debug, Clone, Serialize)]
pub struct QuantReport {
    /// f32 blob size, bytes.
    pub f32_bytes: usize,
    /// int8 blob size, bytes.
    pub int8_bytes: usize,
    /// int8 size as a share of f32.
    pub size_ratio: f64,
    /// Weights and biases.
    pub params: usize,
    /// Calibration images (first N of the training split).
    pub calibration_images: usize,
    /// Held-out images scored (first N of the test split).
    pub heldout_images: usize,
    /// Mean f32 bonus on the held-out images, nats.
    pub mean_bonus_f32: f64,
    /// Max |int8 (dequantised Eq. 7) - f32| bonus, nats.
    pub max_abs_error: f64,
    /// Mean |int8 - f32| bonus, nats.
    pub mean_abs_error: f64,
    /// Spearman correlation of the int8 and f32 bonuses.
    pub spearman: f64,
    /// Spearman correlation of the integer-only and f32 bonuses.
    pub spearman_fixed: f64,
    /// Max |integer-only - dequantised| / |dequantised|.
    pub fixed_max_rel_error: f64,
}

fn images(split: &idx::Split, n: usize) -> Vec<f32> {
    let n = n.min(split.images.count);
    (0..n)
        .flat_map(|i| split.images.image(i).iter().map(|&p| f32::from(p) / 255.0))
        .collect()
}

/// Quantise the f32 blob `f32_blob` (as [`crate::export::to_blob`] wrote it)
/// with the first `calibration` training images of `data_dir`, score the first
/// `heldout` test images with both, and return the int8 bytes and the report.
pub fn quantise_and_report(
    f32_blob: &cb_blob::OwnedBlob,
    data_dir: &Path,
    calibration: usize,
    heldout: usize,
) -> Result<(Vec<u8>, QuantReport), TrainError> {
    if calibration == 0 || heldout < 2 {
        return Err(TrainError::Config(
            "--calibration-count must be >= 1 and --heldout-count >= 2".into(),
        ));
    }
    let data = idx::load_dir(data_dir)?;
    let f32_bytes = f32_blob.to_bytes()?;
    let fm = cb_core::Model::from_bytes(&f32_bytes)?;
    let input = &f32_blob.architecture.input;
    if input.channels != 1 {
        return Err(TrainError::Architecture(format!(
            "the model takes {} channels; IDX images have 1",
            input.channels
        )));
    }
    data.require_image_size(
        usize::from(input.height),
        usize::from(input.width),
        data_dir,
    )?;
    let calib = images(&data.train, calibration);
    let q = cb_blob::quantise::quantise(f32_blob, &calib)?;
    let int8_bytes = q.to_bytes()?;
    let qm = cb_core::quant::QuantModel::from_bytes(&int8_bytes)?;
    let test = images(&data.test, heldout);
    let mut fs = vec![0.0f32; fm.scratch_len()];
    let mut qs = vec![0i8; qm.scratch_len()];
    let (mut f, mut d, mut x) = (Vec::new(), Vec::new(), Vec::new());
    for obs in test.chunks_exact(fm.input_len()) {
        f.push(f64::from(fm.posterior(obs, &mut fs)?.bonus));
        d.push(f64::from(qm.bonus_f32(obs, &mut qs)?));
        x.push(f64::from(qm.bonus_fixed(obs, &mut qs)?.to_f32()));
    }
    let n = f.len() as f64;
    let errs: Vec<f64> = f.iter().zip(&d).map(|(a, b)| (a - b).abs()).collect();
    let report = QuantReport {
        f32_bytes: f32_bytes.len(),
        int8_bytes: int8_bytes.len(),
        size_ratio: int8_bytes.len() as f64 / f32_bytes.len() as f64,
        params: qm.params(),
        calibration_images: calib.len() / fm.input_len(),
        heldout_images: f.len(),
        mean_bonus_f32: f.iter().sum::<f64>() / n,
        max_abs_error: errs.iter().copied().fold(0.0, f64::max),
        mean_abs_error: errs.iter().sum::<f64>() / n,
        spearman: spearman(&f, &d),
        spearman_fixed: spearman(&f, &x),
        fixed_max_rel_error: d
            .iter()
            .zip(&x)
            .map(|(a, b)| (a - b).abs() / a.abs().max(1e-6))
            .fold(0.0, f64::max),
    };
    drop(qm);
    Ok((int8_bytes, report))
}
