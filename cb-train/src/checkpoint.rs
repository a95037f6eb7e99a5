//! Checkpoints: a folder with the network (burn's burnpack), the Adam state
//! (burnpack) and a human-readable `meta.json` (architecture, observation
//! statistics, step, configuration). Written to a temporary folder that is then
//! renamed into place, so a run killed mid-write never leaves a corrupt one.

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::optim::ModuleOptimizer;
use burn::prelude::*;
use cb_core::blob::Architecture;
use serde::{Deserialize, Serialize};

use crate::error::TrainError;
use crate::model::CbNet;
use crate::obs_stats::ObsStats;

/// The readable part of a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Meta {
    /// Network shape.
    pub architecture: Architecture,
    /// Outputs of `q(y|z)` (classes, or target dimension).
    pub decoder_out: Option<usize>,
    /// Observation statistics.
    pub obs_stats: ObsStats,
    /// Optimiser steps taken.
    pub step: u64,
    /// KL weight used.
    pub beta: f64,
    /// Observation clip range.
    pub clip: f32,
}

fn err(path: &Path, reason: impl std::fmt::Display) -> TrainError {
    TrainError::Checkpoint {
        path: path.into(),
        reason: reason.to_string(),
    }
}

/// Save atomically to `dir`.
pub fn save(
    dir: &Path,
    net: &CbNet,
    optim: &ModuleOptimizer,
    meta: &Meta,
) -> Result<(), TrainError> {
    let tmp = with_suffix(dir, "tmp");
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| TrainError::io(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| TrainError::io(&tmp, e))?;
    net.clone()
        .save_file(tmp.join("model.bpk"))
        .map_err(|e| err(dir, format!("saving the network: {e:?}")))?;
    optim
        .save(tmp.join("optim.bpk"))
        .map_err(|e| err(dir, format!("saving the optimiser: {e:?}")))?;
    let json = serde_json::to_string_pretty(meta).map_err(|e| err(dir, e))?;
    std::fs::write(tmp.join("meta.json"), json)
        .map_err(|e| TrainError::io(tmp.join("meta.json"), e))?;
    let old = with_suffix(dir, "old");
    if dir.exists() {
        std::fs::rename(dir, &old).map_err(|e| TrainError::io(dir, e))?;
    }
    std::fs::rename(&tmp, dir).map_err(|e| TrainError::io(dir, e))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(|e| TrainError::io(&old, e))?;
    }
    Ok(())
}

/// Load a checkpoint onto `device`: the network, the optimiser state (into
/// `optim`) and the metadata.
pub fn load(
    dir: &Path,
    optim: ModuleOptimizer,
    device: &Device,
) -> Result<(CbNet, ModuleOptimizer, Meta), TrainError> {
    let meta_path = dir.join("meta.json");
    let json = std::fs::read_to_string(&meta_path).map_err(|e| TrainError::io(&meta_path, e))?;
    let meta: Meta =
        serde_json::from_str(&json).map_err(|e| err(dir, format!("meta.json: {e}")))?;
    let net = CbNet::new(&meta.architecture, meta.decoder_out, device)?
        .try_load_file(dir.join("model.bpk"))
        .map_err(|e| err(dir, format!("model.bpk: {e:?}")))?;
    let optim = optim
        .load(dir.join("optim.bpk"))
        .map_err(|e| err(dir, format!("optim.bpk: {e:?}")))?;
    Ok((net, optim, meta))
}

fn with_suffix(dir: &Path, suffix: &str) -> PathBuf {
    let mut s = dir.as_os_str().to_owned();
    s.push(".");
    s.push(suffix);
    PathBuf::from(s)
}
