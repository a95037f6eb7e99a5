//! SimHash counting (Tang et al. 2017) for PPO: every frame `x_{t+1}` of a
//! rollout is hashed in order; its bonus is `beta / sqrt(n)` with `n` its
//! code's count including itself, then the count is kept.

use std::path::{Path, PathBuf};

use super::interface::{Batch, Exploration};
use crate::error::TrainError;
use crate::method::Method;
use crate::novelty::simhash::SimHash;
use crate::obs_stats::ObsStats;
use crate::rl::config::RlConfig;

/// A SimHash counter over the run so far.
pub struct SimHashBonus {
    hash: SimHash,
}

impl SimHashBonus {
    /// A counter with `bonus.simhash` settings for the world's frames.
    pub fn new(cfg: &RlConfig, seed: u64) -> Result<Self, TrainError> {
        let side = cfg.world.image_side();
        Ok(Self {
            hash: SimHash::new(cfg.bonus.simhash, side, side, seed ^ 0x5117)?,
        })
    }

    /// Distinct codes seen so far.
    pub fn distinct(&self) -> usize {
        self.hash.distinct()
    }
}

impl Exploration for SimHashBonus {
    fn method(&self) -> Method {
        Method::SimHash
    }

    fn uses_normalised(&self) -> bool {
        false
    }

    fn rewards(&mut self, batch: &Batch<'_>) -> Result<Vec<f32>, TrainError> {
        let len = batch.side * batch.side;
        let mut out = Vec::with_capacity(batch.len());
        for frame in batch.next_obs.chunks_exact(len) {
            // `bonus` counts the frame itself (n + 1), then it is recorded.
            out.push(self.hash.bonus(frame)? as f32);
            self.hash.observe(frame)?;
        }
        Ok(out)
    }

    /// Each frame's bonus were it seen once more (its count plus one),
    /// without recording it.
    fn score(&self, batch: &Batch<'_>) -> Result<Vec<f32>, TrainError> {
        let len = batch.side * batch.side;
        batch
            .next_obs
            .chunks_exact(len)
            .map(|frame| Ok(self.hash.bonus(frame)? as f32))
            .collect()
    }

    fn trains(&self) -> bool {
        false
    }

    fn train_step(&mut self, _: &Batch<'_>, _: &[usize]) -> Result<f32, TrainError> {
        Ok(0.0)
    }

    /// Counts are not a cb-core model: nothing to export.
    fn export(&self, _: &ObsStats, _: &Path) -> Result<Vec<PathBuf>, TrainError> {
        Ok(Vec::new())
    }
}
