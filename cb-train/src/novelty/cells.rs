//! The static novelty experiment's cell store: what one unit measured
//! (`cells/<key>.json`), reading finished cells back for a resume, and the
//! invocation log (`runs.csv`) that keeps a stopped run's wall time.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::TrainError;
use crate::novelty::config::{Method, Unit};

/// Mean bonus of one method in one unit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MethodScore {
    /// The method.
    pub method: Method,
    /// Mean bonus over the held-out target images.
    pub mean: f64,
    /// Standard deviation of the bonus over those images.
    pub std: f64,
    /// Seconds to train and score.
    pub seconds: f64,
}

/// What one unit measured (the content of `cells/<key>.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellResult {
    /// The unit.
    pub unit: Unit,
    /// Training images in all.
    pub train_images: usize,
    /// Training images of the target class.
    pub target_train_images: usize,
    /// Training images that were distracted.
    pub distracted_train_images: usize,
    /// Held-out target images scored.
    pub test_images: usize,
    /// One score per method.
    pub scores: Vec<MethodScore>,
    /// Wall time of the unit, seconds.
    pub seconds: f64,
}

impl CellResult {
    /// The score of `m`, if it ran.
    pub fn score(&self, m: Method) -> Option<f64> {
        self.scores.iter().find(|s| s.method == m).map(|s| s.mean)
    }
}

/// Append one line per computing invocation to `runs.csv` (cells computed,
/// wall seconds, worker threads), so the wall time of a run that was stopped
/// and resumed, or re-reported, is not lost.
pub(crate) fn log_invocation(
    out: &Path,
    cells: usize,
    seconds: f64,
    jobs: usize,
) -> Result<(), TrainError> {
    use std::io::Write;
    let path = out.join("runs.csv");
    let new = !path.exists();
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&path)
        .map_err(|e| TrainError::io(&path, e))?;
    if new {
        writeln!(f, "cells,wall_seconds,jobs").map_err(|e| TrainError::io(&path, e))?;
    }
    writeln!(f, "{cells},{seconds:.1},{jobs}").map_err(|e| TrainError::io(&path, e))
}

/// Sum of `runs.csv`: (cells, wall seconds) over all computing invocations.
pub fn logged_runs(out: &Path) -> (usize, f64) {
    let Ok(text) = std::fs::read_to_string(out.join("runs.csv")) else {
        return (0, 0.0);
    };
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let mut it = l.split(',');
            Some((
                it.next()?.parse::<usize>().ok()?,
                it.next()?.parse::<f64>().ok()?,
            ))
        })
        .fold((0, 0.0), |(c, s), (a, b)| (c + a, s + b))
}

pub(crate) fn read_cell(path: &Path) -> Option<CellResult> {
    crate::json_file::read_finished(path)
}
