//! Where the Treasure Hunt experiment keeps its runs: one folder per run,
//! `runs/<onset>-<method>-s<seed>/`, finished once its `summary.json` exists.

use std::path::{Path, PathBuf};

use treasure_hunt::Onset;

use crate::rl::exploration::Method;
use crate::rl::ppo::RunSummary;

/// Folder name of one run.
pub fn run_name(onset: Onset, method: Method, seed: u64) -> String {
    format!("{}-{}-s{seed}", onset.name(), method.key())
}

/// A finished run's summary, if its folder has one.
pub fn read_summary(dir: &Path) -> Option<RunSummary> {
    crate::json_file::read_finished(&dir.join("summary.json"))
}

/// Folder of a run inside an experiment folder.
pub fn run_dir(out: &Path, onset: Onset, method: Method, seed: u64) -> PathBuf {
    out.join("runs").join(run_name(onset, method, seed))
}
