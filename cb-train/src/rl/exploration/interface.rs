//! What every exploration model sees and does: the rollout as a [`Batch`],
//! the [`Exploration`] trait, and the helpers the models share (batched
//! inference in chunks, writing a blob).

use std::path::{Path, PathBuf};

use burn::prelude::*;

use crate::error::TrainError;
use crate::method::Method;
use crate::obs_stats::ObsStats;

/// A rollout as the exploration model sees it; every per-transition slice is
/// time-major and has one entry (or one frame) per transition.
#[derive(Debug, Clone, Copy)]
pub struct Batch<'a> {
    /// Frames `x_t` in [0, 1].
    pub obs: &'a [f32],
    /// Frames `x_{t+1}` in [0, 1].
    pub next_obs: &'a [f32],
    /// `x_t` normalised by the exploration statistics and clipped.
    pub obs_norm: &'a [f32],
    /// `x_{t+1}` normalised and clipped.
    pub next_norm: &'a [f32],
    /// Actions `a_t` (policy indices).
    pub actions: &'a [usize],
    /// Extrinsic lambda-returns of `x_t` (CB's target `y`).
    pub ext_returns: &'a [f32],
    /// Frame side in pixels.
    pub side: usize,
}

impl Batch<'_> {
    /// Number of transitions.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// True for an empty rollout.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// Rows `idx` of a per-frame slice (`side * side` values per row).
    pub fn frames(&self, frames: &[f32], idx: &[usize]) -> Vec<f32> {
        let len = self.side * self.side;
        let mut out = Vec::with_capacity(idx.len() * len);
        for &i in idx {
            out.extend_from_slice(&frames[i * len..(i + 1) * len]);
        }
        out
    }

    /// Rows `idx` of a per-frame slice as a `[n, 1, side, side]` tensor.
    pub fn frames_tensor(&self, frames: &[f32], idx: &[usize], device: &Device) -> Tensor<4> {
        let data = self.frames(frames, idx);
        Tensor::from_data(
            TensorData::new(data, [idx.len(), 1, self.side, self.side]),
            device,
        )
    }
}

/// An exploration bonus: scores transitions and learns from rollouts.
pub trait Exploration: Send {
    /// Which method this is.
    fn method(&self) -> Method;

    /// Whether the model reads the normalised frames (and so needs the
    /// runner to keep observation statistics).
    fn uses_normalised(&self) -> bool {
        true
    }

    /// The raw bonus of every transition of `batch` (before intrinsic-reward
    /// scaling), scored on `x_{t+1}` as RND and CB do. Called once per
    /// rollout, before the rollout's `train_step`s (CB folds the rollout's
    /// returns into its target statistics here).
    fn rewards(&mut self, batch: &Batch<'_>) -> Result<Vec<f32>, TrainError>;

    /// The raw bonus of every transition of `batch` as the model stands,
    /// changing nothing (no counts, target statistics or caches): for
    /// reading the bonus on frames that are not the rollout's.
    fn score(&self, batch: &Batch<'_>) -> Result<Vec<f32>, TrainError>;

    /// Whether [`Exploration::train_step`] does any work (false for a model
    /// that does not learn by gradient): the update gives it no thread.
    fn trains(&self) -> bool {
        true
    }

    /// One optimiser step on transitions `idx` of `batch`; returns the loss
    /// (0 for a model that does not learn by gradient).
    fn train_step(&mut self, batch: &Batch<'_>, idx: &[usize]) -> Result<f32, TrainError>;

    /// Write the trained model's cb-core blobs (if it has any) into `dir`,
    /// with the exploration statistics `stats`; returns the files written.
    fn export(&self, stats: &ObsStats, dir: &Path) -> Result<Vec<PathBuf>, TrainError>;
}

/// Batched inference of `f` over the rollout's frames in a per-frame slice
/// (one frame per transition), in chunks, concatenating `f`'s per-row
/// outputs.
pub(crate) fn map_chunks(
    batch: &Batch<'_>,
    frames: &[f32],
    f: impl FnMut(Tensor<4>) -> Result<Vec<f32>, TrainError>,
) -> Result<Vec<f32>, TrainError> {
    let len = batch.side * batch.side;
    let rows = batch
        .len()
        .checked_mul(len)
        .and_then(|end| frames.get(..end))
        .ok_or(TrainError::Internal("fewer frames than transitions"))?;
    map_frames(rows, batch.side, f)
}

/// Batched inference of `f` over every whole `side x side` frame of
/// `frames`, 512 at a time, concatenating `f`'s per-row outputs.
pub(crate) fn map_frames(
    frames: &[f32],
    side: usize,
    mut f: impl FnMut(Tensor<4>) -> Result<Vec<f32>, TrainError>,
) -> Result<Vec<f32>, TrainError> {
    let len = side * side;
    let mut out = Vec::new();
    if len == 0 {
        return Ok(out);
    }
    let device = Device::flex();
    let whole = &frames[..frames.len() / len * len];
    for chunk in whole.chunks(512 * len) {
        let data = TensorData::new(chunk.to_vec(), [chunk.len() / len, 1, side, side]);
        out.extend(f(Tensor::from_data(data, &device))?);
    }
    Ok(out)
}

pub(crate) use crate::export::values;

/// A network's cb-core blob as bytes, its inputs normalised by `stats` and
/// clipped at `clip`.
pub(crate) fn blob_bytes(
    net: &crate::model::CbNet,
    stats: &ObsStats,
    clip: f32,
) -> Result<Vec<u8>, TrainError> {
    let blob = crate::export::to_blob(
        net,
        stats,
        cb_core::blob::Preprocess {
            clip,
            ..cb_core::blob::Preprocess::default()
        },
    )?;
    Ok(blob.to_bytes()?)
}

/// Write one blob file.
pub(crate) fn write_blob(
    net: &crate::model::CbNet,
    stats: &ObsStats,
    clip: f32,
    path: PathBuf,
) -> Result<PathBuf, TrainError> {
    let bytes = blob_bytes(net, stats, clip)?;
    crate::json_file::write_file(&path, &bytes)?;
    Ok(path)
}
