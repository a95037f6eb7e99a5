//! Random Network Distillation for PPO: a predictor trained to match a fixed
//! random target network on normalised frames; the bonus of `x_{t+1}` is the
//! mean squared difference of their outputs.

use std::path::{Path, PathBuf};

use burn::prelude::*;

use super::interface::{Batch, Exploration, map_chunks, values, write_blob};
use crate::error::TrainError;
use crate::method::Method;
use crate::obs_stats::ObsStats;
use crate::rl::config::RlConfig;
use crate::rnd::{RndPair, feature_heads, with_extra_dense};
use crate::train::training_device;

/// RND's predictor and target, with the learning rate and clip.
pub struct RndBonus {
    pair: RndPair,
    lr: f64,
    clip: f32,
}

impl RndBonus {
    /// Fresh networks on the configured trunk with `bonus.features` outputs,
    /// the predictor with `bonus.rnd_predictor_extra` more dense layers.
    pub fn new(cfg: &RlConfig, seed: u64) -> Result<Self, TrainError> {
        let b = &cfg.bonus;
        let arch = cfg
            .net
            .architecture(cfg.world.image_side(), feature_heads(b.features))?;
        let predictor = with_extra_dense(&arch, b.rnd_predictor_extra, b.rnd_predictor_width)?;
        Ok(Self {
            pair: RndPair::with_predictor(&arch, &predictor, seed)?.with_conv_kernel(cfg.net.conv),
            lr: cfg.bonus.lr,
            clip: cfg.bonus.clip,
        })
    }
}

impl Exploration for RndBonus {
    fn method(&self) -> Method {
        Method::Rnd
    }

    fn rewards(&mut self, batch: &Batch<'_>) -> Result<Vec<f32>, TrainError> {
        self.score(batch)
    }

    fn score(&self, batch: &Batch<'_>) -> Result<Vec<f32>, TrainError> {
        let scorer = self.pair.scorer();
        map_chunks(batch, batch.next_norm, |x| values(scorer.errors(x)?))
    }

    fn train_step(&mut self, batch: &Batch<'_>, idx: &[usize]) -> Result<f32, TrainError> {
        let goal = self
            .pair
            .goals(batch.frames_tensor(batch.next_norm, idx, &Device::flex()))?;
        let device = training_device();
        let goal = Tensor::<2>::from_data(goal.into_data(), &device);
        let x = batch.frames_tensor(batch.next_norm, idx, &device);
        self.pair.train_step(x, goal, self.lr)
    }

    fn export(&self, stats: &ObsStats, dir: &Path) -> Result<Vec<PathBuf>, TrainError> {
        Ok(vec![
            write_blob(
                &self.pair.predictor.valid(),
                stats,
                self.clip,
                dir.join("rnd-predictor.cbnb"),
            )?,
            write_blob(
                &self.pair.target,
                stats,
                self.clip,
                dir.join("rnd-target.cbnb"),
            )?,
        ])
    }
}
