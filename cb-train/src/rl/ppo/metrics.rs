//! What a PPO run records: one [`UpdateRow`] per update (`metrics.csv`) and
//! the [`RunSummary`] (`summary.json`), and the per-update bookkeeping that
//! fills them.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::TrainError;
use crate::stats::mean_f32;

/// One row of `metrics.csv`. Episode columns are empty (NaN) in updates
/// where no episode ended; reward columns where no frame qualified.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct UpdateRow {
    /// Update index, from 0.
    pub update: usize,
    /// Environment steps so far (all environments).
    pub env_steps: u64,
    /// Wall seconds since the run started (after observation
    /// initialisation).
    pub seconds: f64,
    /// Environment steps per second of this update (rollout + training).
    pub steps_per_sec: f64,
    /// Seconds of this update spent scoring and training the exploration
    /// model (the rest is the rollout and PPO itself).
    pub bonus_seconds: f64,
    /// Episodes finished so far.
    pub episodes: usize,
    /// Mean extrinsic return of the episodes that ended in this update.
    pub episode_return: f32,
    /// Their mean map coverage (share of cells visited).
    pub episode_coverage: f32,
    /// Their mean share of distracted frames.
    pub episode_distracted: f32,
    /// Items taken per 1,000 steps in this rollout.
    pub items_per_1k: f32,
    /// Mean raw intrinsic reward on distracted frames `x_{t+1}`.
    pub int_distracted: f32,
    /// Mean raw intrinsic reward on clean frames.
    pub int_clean: f32,
    /// Share of this rollout's frames that were distracted.
    pub distracted_share: f32,
    /// Mean coverage of the current episodes at the rollout's end.
    pub coverage: f32,
    /// Mean clipped-surrogate loss.
    pub policy_loss: f32,
    /// Mean value loss (both heads).
    pub value_loss: f32,
    /// Mean policy entropy, nats.
    pub entropy: f32,
    /// Mean exploration-model loss.
    pub bonus_loss: f32,
    /// Mean `(r - 1) - ln r` over all minibatch samples, `r` the probability
    /// ratio: an estimate of the KL between the rollout and updated policies.
    pub approx_kl: f64,
    /// Share of minibatch samples whose ratio was outside the clip range.
    pub clip_fraction: f64,
    /// Standard deviation the intrinsic rewards were divided by.
    pub int_scale: f64,
}

/// `summary.json`: the run's final numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Method name.
    pub method: String,
    /// Onset name.
    pub onset: String,
    /// Seed.
    pub seed: u64,
    /// Environment steps taken.
    pub env_steps: u64,
    /// Wall seconds of the run.
    pub seconds: f64,
    /// Mean environment steps per second over the run.
    pub steps_per_sec: f64,
    /// Mean extrinsic return of the last batch of finished episodes (NaN if
    /// none finished; written as `null`, read back as NaN).
    #[serde(deserialize_with = "null_as_nan")]
    pub final_return: f32,
    /// Their mean coverage.
    #[serde(deserialize_with = "null_as_nan")]
    pub final_coverage: f32,
    /// Their mean share of distracted frames.
    #[serde(deserialize_with = "null_as_nan")]
    pub final_distracted: f32,
    /// Items per 1,000 steps over the last 10% of updates.
    #[serde(deserialize_with = "null_as_nan")]
    pub final_items_per_1k: f32,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// serde_json writes a NaN as `null`; read it back as NaN.
fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
    Ok(Option::<f32>::deserialize(d)?.unwrap_or(f32::NAN))
}

/// An episode's numbers as the metrics use them: return, coverage, share
/// of distracted frames.
pub type Episode = [f32; 3];

/// Column `k` of `episodes`, averaged (NaN when there are none).
pub fn episode_mean(episodes: &[Episode], k: usize) -> f32 {
    mean_f32(&episodes.iter().map(|e| e[k]).collect::<Vec<_>>())
}

/// Mean of the raw intrinsic rewards whose frame's distraction flag is
/// `want` (NaN when no frame qualifies).
pub fn split_mean(raw_int: &[f32], distracted: &[bool], want: bool) -> f32 {
    let v: Vec<f32> = raw_int
        .iter()
        .zip(distracted)
        .filter(|(_, d)| **d == want)
        .map(|(r, _)| *r)
        .collect();
    mean_f32(&v)
}

/// `metrics.csv`, one row appended and flushed per update so that a running
/// experiment can be watched.
pub struct MetricsLog {
    path: PathBuf,
    csv: csv::Writer<std::fs::File>,
}

impl MetricsLog {
    /// Create `metrics.csv` in `dir`.
    pub fn create(dir: &Path) -> Result<Self, TrainError> {
        let path = dir.join("metrics.csv");
        let csv = csv::Writer::from_path(&path).map_err(|e| TrainError::io(&path, e.into()))?;
        Ok(Self { path, csv })
    }

    /// Append `row` and flush.
    pub fn append(&mut self, row: &UpdateRow) -> Result<(), TrainError> {
        self.csv
            .serialize(row)
            .map_err(|e| TrainError::io(&self.path, e.into()))?;
        self.flush()
    }

    /// Flush what is buffered.
    pub fn flush(&mut self) -> Result<(), TrainError> {
        self.csv.flush().map_err(|e| TrainError::io(&self.path, e))
    }
}
