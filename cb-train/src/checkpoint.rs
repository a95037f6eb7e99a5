//! Checkpoints: a folder with the network (burn's burnpack), the Adam state
//! (burnpack) and a human-readable `meta.json` (architecture, observation
//! statistics, step, configuration, and the size and SHA-256 of each
//! burnpack, checked on load). Written to a staging folder that then
//! replaces the old one whole ([`crate::atomic_dir`]), so a run killed
//! mid-write never leaves a corrupt or mixed one.

use std::collections::BTreeMap;
use std::path::Path;

use sha2::{Digest, Sha256};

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
    /// Training epochs completed so far (a resumed run's log continues from
    /// here).
    #[serde(default)]
    pub epochs: u64,
    /// Size and SHA-256 of every other file of the checkpoint.
    #[serde(default)]
    pub files: BTreeMap<String, FileSum>,
}

/// Size and hash of one checkpoint file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileSum {
    /// Bytes.
    pub bytes: u64,
    /// SHA-256, hex.
    pub sha256: String,
}

fn sum(path: &Path) -> Result<FileSum, TrainError> {
    let bytes = std::fs::read(path).map_err(|e| TrainError::io(path, e))?;
    let hash = Sha256::digest(&bytes);
    Ok(FileSum {
        bytes: bytes.len() as u64,
        sha256: hash.iter().map(|b| format!("{b:02x}")).collect(),
    })
}

/// The checkpoint's data files.
const FILES: [&str; 2] = ["model.bpk", "optim.bpk"];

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
    let tmp = crate::atomic_dir::staging(dir)?;
    net.clone()
        .save_file(tmp.join("model.bpk"))
        .map_err(|e| err(dir, format!("saving the network: {e:?}")))?;
    optim
        .save(tmp.join("optim.bpk"))
        .map_err(|e| err(dir, format!("saving the optimiser: {e:?}")))?;
    let mut meta = meta.clone();
    meta.files = FILES
        .iter()
        .map(|f| Ok((f.to_string(), sum(&tmp.join(f))?)))
        .collect::<Result<_, TrainError>>()?;
    let json = serde_json::to_string_pretty(&meta).map_err(|e| err(dir, e))?;
    crate::json_file::write_file(&tmp.join("meta.json"), json.as_bytes())?;
    crate::atomic_dir::commit(&tmp, dir)
}

/// Load a checkpoint onto `device`: the network, the optimiser state (into
/// `optim`) and the metadata.
pub fn load(
    dir: &Path,
    optim: ModuleOptimizer,
    device: &Device,
) -> Result<(CbNet, ModuleOptimizer, Meta), TrainError> {
    // A fallback swap killed between its renames leaves the checkpoint in
    // `dir.old`: read it there (only a writer, under its lock, moves it back).
    let old = crate::atomic_dir::sibling(dir, "old")?;
    let dir = if !dir.exists() && old.is_dir() {
        old.as_path()
    } else {
        dir
    };
    let meta_path = dir.join("meta.json");
    let json = std::fs::read_to_string(&meta_path).map_err(|e| TrainError::io(&meta_path, e))?;
    let meta: Meta =
        serde_json::from_str(&json).map_err(|e| err(dir, format!("meta.json: {e}")))?;
    for f in FILES {
        let want = meta.files.get(f).ok_or_else(|| {
            err(
                dir,
                format!(
                    "meta.json has no checksum for {f}: a checkpoint from an older cb-train, which this one cannot verify; rerun the training that wrote it"
                ),
            )
        })?;
        let got = sum(&dir.join(f))?;
        if &got != want {
            return Err(err(
                dir,
                format!(
                    "{f} is damaged or replaced: {} bytes with SHA-256 {}, meta.json records {} bytes with {}",
                    got.bytes, got.sha256, want.bytes, want.sha256
                ),
            ));
        }
    }
    let net = CbNet::new(&meta.architecture, meta.decoder_out, device)?
        .try_load_file(dir.join("model.bpk"))
        .map_err(|e| err(dir, format!("model.bpk: {e:?}")))?;
    let optim = optim
        .load(dir.join("optim.bpk"))
        .map_err(|e| err(dir, format!("optim.bpk: {e:?}")))?;
    Ok((net, optim, meta))
}
