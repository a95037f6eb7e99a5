//! Random Network Distillation (Burda et al. 2019) for static images: a
//! predictor learns to match the output of a fixed, randomly initialised
//! target network; the bonus is the predictor's mean squared error.
//!
//! The networks are [`crate::rnd`]'s pair with the compressor's trunk and
//! [`RND_OUTPUTS`] features; they export as ordinary cb-core blobs and the
//! bonus is computed by cb-core like CB's.

use burn::prelude::*;
use cb_core::blob::Architecture;

use crate::error::TrainError;
use crate::model::CbNet;
use crate::obs_stats::ObsStats;
use crate::paired_order::{PairedOrder, keys_or_positions};
use crate::rnd::{RndPair, feature_architecture};
use crate::train::{TrainConfig, training_device};

/// Outputs of the target and predictor networks.
pub const RND_OUTPUTS: u16 = 32;

/// A trained predictor with its fixed target.
pub struct RndTrained {
    /// The predictor (inference device).
    pub predictor: CbNet,
    /// The target (inference device).
    pub target: CbNet,
    /// Observation statistics of the training set.
    pub stats: ObsStats,
    /// Mean squared error per step.
    pub log: Vec<f32>,
}

/// The target network's outputs for every (normalised) image, row-major.
fn target_outputs(
    pair: &RndPair,
    normalised: &[f32],
    [c, h, w]: [usize; 3],
) -> Result<Vec<f32>, TrainError> {
    let len = c * h * w;
    let device = Device::flex();
    let mut out = Vec::with_capacity(normalised.len() / len * usize::from(RND_OUTPUTS));
    for chunk in normalised.chunks(256 * len) {
        let x = Tensor::<4>::from_data(
            TensorData::new(chunk.to_vec(), [chunk.len() / len, c, h, w]),
            &device,
        );
        let y = crate::export::values(pair.goals(x)?)?;
        out.extend_from_slice(&y);
    }
    Ok(out)
}

/// Train an RND predictor on `images` (`n x len`, the trainer's [0, 1] scale)
/// for `cfg.epochs` epochs; `cfg.beta` is ignored. The batch order follows
/// `keys` (one per image; `None` = positions) as in
/// [`crate::train::train_classifier_from`].
pub fn train_rnd(
    trunk: &Architecture,
    images: &[f32],
    keys: Option<&[u64]>,
    cfg: &TrainConfig,
) -> Result<RndTrained, TrainError> {
    let arch = feature_architecture(trunk, RND_OUTPUTS);
    let [c, h, w] = [arch.input.channels, arch.input.height, arch.input.width].map(usize::from);
    let len = c * h * w;
    if len == 0 || images.is_empty() || !images.len().is_multiple_of(len) {
        return Err(TrainError::InputShape(format!(
            "{} pixels are not whole images of {len}",
            images.len()
        )));
    }
    if cfg.batch_size == 0 || cfg.epochs == 0 || !(cfg.lr.is_finite() && cfg.lr > 0.0) {
        return Err(TrainError::Config(
            "batch size, epochs and lr must be positive".into(),
        ));
    }
    let device = training_device();
    let mut pair = RndPair::new(&arch, cfg.seed)?;
    let mut stats = ObsStats::new(len);
    stats.update(images);
    let normalised = stats.normalise(images, cfg.clip);
    let n = images.len() / len;
    // The target is fixed: its outputs are computed once, without a graph.
    let goals = target_outputs(&pair, &normalised, [c, h, w])?;
    let outputs = usize::from(RND_OUTPUTS);
    let keys = keys_or_positions(keys, n)?;
    let schedule = PairedOrder::new(cfg.seed);
    let mut log = Vec::new();
    for epoch in 0..cfg.epochs as u64 {
        let order = schedule.epoch_order(epoch, &keys);
        for batch in order.chunks(cfg.batch_size) {
            let mut x = Vec::with_capacity(batch.len() * len);
            let mut y = Vec::with_capacity(batch.len() * outputs);
            for &i in batch {
                x.extend_from_slice(&normalised[i * len..(i + 1) * len]);
                y.extend_from_slice(&goals[i * outputs..(i + 1) * outputs]);
            }
            let xt = Tensor::<4>::from_data(TensorData::new(x, [batch.len(), c, h, w]), &device);
            let goal = Tensor::<2>::from_data(TensorData::new(y, [batch.len(), outputs]), &device);
            log.push(pair.train_step(xt, goal, cfg.lr)?);
        }
    }
    Ok(RndTrained {
        predictor: pair.predictor.valid(),
        target: pair.target,
        stats,
        log,
    })
}
