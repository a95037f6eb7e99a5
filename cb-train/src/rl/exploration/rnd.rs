//! Random Network Distillation for PPO: a predictor trained to match a fixed
//! random target network on normalised frames; the bonus of `x_{t+1}` is the
//! mean squared difference of their outputs.

use std::path::{Path, PathBuf};

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use cb_core::blob::Heads;

use super::{Batch, Exploration, Method, map_chunks, values, write_blob};
use crate::error::TrainError;
use crate::model::CbNet;
use crate::obs_stats::ObsStats;
use crate::rl::config::RlConfig;
use crate::train::{scalar, training_device};

pub(crate) use crate::novelty::rnd::head;

/// Heads of a feature network with `outputs` outputs.
pub(crate) fn feature_heads(outputs: u16) -> Heads {
    Heads {
        latent: None,
        policy_actions: None,
        value_outputs: Some(outputs),
    }
}

/// RND's predictor, target and optimiser.
pub struct RndBonus {
    predictor: CbNet,
    target: CbNet,
    optim: ModuleOptimizer,
    lr: f64,
    clip: f32,
}

impl RndBonus {
    /// Fresh networks on the configured trunk with `bonus.features` outputs.
    pub fn new(cfg: &RlConfig, seed: u64) -> Result<Self, TrainError> {
        let arch = cfg
            .net
            .architecture(cfg.world.image_side(), feature_heads(cfg.bonus.features))?;
        let device = training_device();
        Ok(Self {
            predictor: CbNet::new_seeded(&arch, None, &device, seed ^ 0x52AD)?,
            target: CbNet::new_seeded(&arch, None, &device, seed ^ 0x7A46)?.valid(),
            optim: AdamConfig::new().init(),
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
        let predictor = self.predictor.valid();
        let target = &self.target;
        map_chunks(batch, batch.next_norm, |x| {
            let err = head(&predictor, x.clone())? - head(target, x)?;
            values(err.powi_scalar(2).mean_dim(1))
        })
    }

    fn train_step(&mut self, batch: &Batch<'_>, idx: &[usize]) -> Result<f32, TrainError> {
        let goal = head(
            &self.target,
            batch.frames_tensor(batch.next_norm, idx, &Device::flex()),
        )?;
        let device = training_device();
        let goal = Tensor::<2>::from_data(goal.into_data(), &device);
        let x = batch.frames_tensor(batch.next_norm, idx, &device);
        let loss = (head(&self.predictor, x)? - goal)
            .powi_scalar(2)
            .mean_dim(1)
            .mean();
        let value = scalar(loss.clone());
        let grads = GradientsParams::from_grads(loss.backward(), &self.predictor);
        self.predictor = self.optim.step(self.lr, self.predictor.clone(), grads);
        Ok(value)
    }

    fn export(&self, stats: &ObsStats, dir: &Path) -> Result<Vec<PathBuf>, TrainError> {
        Ok(vec![
            write_blob(
                &self.predictor.valid(),
                stats,
                self.clip,
                dir.join("rnd-predictor.cbnb"),
            )?,
            write_blob(&self.target, stats, self.clip, dir.join("rnd-target.cbnb"))?,
        ])
    }
}
