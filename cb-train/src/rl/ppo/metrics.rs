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
    /// Wall-clock seconds the exploration model added to this update: its
    /// scoring, and its training (all of it when it trains after the policy;
    /// what is left once the policy's steps are done when it trains on a
    /// thread of its own, `ppo.bonus_thread`).
    pub bonus_seconds: f64,
    /// Seconds of this update spent collecting the rollout (acting and
    /// stepping the worlds).
    pub rollout_seconds: f64,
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
    /// Mean raw intrinsic reward on frames `x_{t+1}` showing the item.
    pub int_item: f32,
    /// Mean raw intrinsic reward on frames not showing it.
    pub int_no_item: f32,
    /// Mean raw bonus of the fixed probe transitions after this update's
    /// training ([`super::diagnostics::ProbeFrames`]).
    pub probe_bonus: f32,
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
    /// Spearman correlation over cells of visits with the late bonus
    /// ([`super::diagnostics::CellBonus`]; negative for a count-like bonus).
    #[serde(default = "nan", deserialize_with = "null_as_nan_f64")]
    pub bonus_visit_spearman: f64,
    /// Over the last 10% of updates: mean raw bonus on frames showing the
    /// item over frames not showing it.
    #[serde(default = "nan32", deserialize_with = "null_as_nan")]
    pub item_bonus_ratio: f32,
    /// Mean probe bonus after the first update.
    #[serde(default = "nan32", deserialize_with = "null_as_nan")]
    pub probe_bonus_first: f32,
    /// Mean probe bonus over the last 10% of updates.
    #[serde(default = "nan32", deserialize_with = "null_as_nan")]
    pub probe_bonus_last: f32,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// serde_json writes a NaN as `null`; read it back as NaN.
fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f32, D::Error> {
    Ok(Option::<f32>::deserialize(d)?.unwrap_or(f32::NAN))
}

/// [`null_as_nan`] for an `f64`.
fn null_as_nan_f64<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// NaN, for a summary written before a field existed.
fn nan() -> f64 {
    f64::NAN
}

/// NaN as an `f32`.
fn nan32() -> f32 {
    f32::NAN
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
