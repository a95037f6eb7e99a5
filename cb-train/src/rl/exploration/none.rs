//! PPO without an intrinsic reward.

use std::path::{Path, PathBuf};

use super::interface::{Batch, Exploration};
use crate::error::TrainError;
use crate::method::Method;
use crate::obs_stats::ObsStats;

/// The zero bonus.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoBonus;

impl Exploration for NoBonus {
    fn method(&self) -> Method {
        Method::None
    }

    fn uses_normalised(&self) -> bool {
        false
    }

    fn rewards(&mut self, batch: &Batch<'_>) -> Result<Vec<f32>, TrainError> {
        Ok(vec![0.0; batch.len()])
    }

    fn score(&self, batch: &Batch<'_>) -> Result<Vec<f32>, TrainError> {
        Ok(vec![0.0; batch.len()])
    }

    fn trains(&self) -> bool {
        false
    }

    fn train_step(&mut self, _: &Batch<'_>, _: &[usize]) -> Result<f32, TrainError> {
        Ok(0.0)
    }

    fn export(&self, _: &ObsStats, _: &Path) -> Result<Vec<PathBuf>, TrainError> {
        Ok(Vec::new())
    }
}
