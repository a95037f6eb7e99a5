//! The Treasure Hunt experiment (paper Fig. 5): every method x onset x seed,
//! each run in its own folder, skipped by a rerun once its `summary.json`
//! exists; then learning curves and a table.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use treasure_hunt::Onset;

use crate::error::TrainError;
use crate::json_file::write_json;
pub use crate::rl::experiment_config::{ExperimentConfig, FORMAT};
use crate::rl::exploration::Method;
use crate::rl::ppo::{self, RunSpec, RunSummary};
pub use crate::rl::run_store::{read_summary, run_dir, run_name};
pub use crate::stats::mean_sd;

/// What a call to [`run`] did and found.
#[derive(Debug, Clone, Serialize)]
pub struct Outcome {
    /// Runs in the grid.
    pub total: usize,
    /// Runs trained by this call.
    pub run_now: usize,
    /// Wall seconds of this call.
    pub seconds: f64,
    /// Summaries of every finished run, by folder name.
    pub summaries: BTreeMap<String, RunSummary>,
    /// The markdown table written to `report.md`.
    pub table: String,
}

/// Run every unfinished cell of `exp` under `out` with `jobs` worker threads,
/// then write `report.md`, `results.csv` and a learning-curve PNG per onset.
pub fn run(
    exp: &ExperimentConfig,
    out: &Path,
    jobs: usize,
    progress: bool,
) -> Result<Outcome, TrainError> {
    exp.validate()?;
    if jobs == 0 {
        return Err(TrainError::Config("--jobs must be at least 1".into()));
    }
    // `jobs` runs train at once
    exp.rl
        .check_memory(exp.max_memory_mib, jobs.min(exp.runs().len()) as u64)?;
    std::fs::create_dir_all(out).map_err(|e| TrainError::io(out, e))?;
    let _lock = crate::out_lock::OutLock::folder(out)?;
    let config_path = out.join("experiment.json");
    if let Ok(text) = std::fs::read_to_string(&config_path) {
        let bad = |e: serde_json::Error| TrainError::Data {
            path: config_path.clone(),
            reason: e.to_string(),
        };
        let stored: serde_json::Value = serde_json::from_str(&text).map_err(bad)?;
        // Settings written before `net.conv` existed were trained with
        // burn's own convolution: they resume only with `net.conv = "burn"`.
        let had_conv = stored["rl"]["net"].get("conv").is_some();
        let mut old: ExperimentConfig = serde_json::from_value(stored).map_err(bad)?;
        if !had_conv {
            old.rl.net.conv = crate::conv_gemm::ConvKernel::Burn;
        }
        // Where the exploration model trains changes no result (tested), so
        // runs resume whichever way they were started.
        old.rl.ppo.bonus_thread = exp.rl.ppo.bonus_thread;
        if old.rl != exp.rl {
            return Err(TrainError::OutputFolder {
                path: out.to_path_buf(),
                reason: "holds runs with other settings; choose another --out".into(),
            });
        }
        if old.format != exp.format {
            return Err(TrainError::OutputFolder {
                path: out.to_path_buf(),
                reason: format!(
                    "holds runs of an older cb-train (format {}, now {}) that would not match new ones; choose another --out",
                    old.format, exp.format
                ),
            });
        }
    }
    write_json(&config_path, exp)?;
    let runs = exp.runs();
    let pending: Vec<(Onset, Method, u64)> = runs
        .iter()
        .filter(|(o, m, s)| read_summary(&run_dir(out, *o, *m, *s)).is_none())
        .copied()
        .collect();
    let bar = crate::progress::bar(progress, pending.len() as u64, "treasure-hunt", "runs")?;
    bar.set_message(format!("{} already done", runs.len() - pending.len()));
    let t0 = Instant::now();
    crate::workers::for_each(pending.len(), jobs, |i| {
        let (onset, method, seed) = pending[i];
        let name = run_name(onset, method, seed);
        let spec = RunSpec {
            method,
            onset,
            seed,
            out: run_dir(out, onset, method, seed),
            progress: progress && jobs == 1,
        };
        let (summary, _) = ppo::run(&exp.rl, &spec).map_err(|e| TrainError::Run {
            name: name.clone(),
            source: Box::new(e),
        })?;
        bar.set_message(format!(
            "last {name}: return {:.1}, {:.0} steps/s",
            summary.final_return, summary.steps_per_sec
        ));
        bar.inc(1);
        Ok::<(), TrainError>(())
    })
    .inspect_err(|_| bar.finish_and_clear())?;
    bar.finish_and_clear();
    let seconds = t0.elapsed().as_secs_f64();
    let (summaries, table) = report_finished(exp, out)?;
    if !pending.is_empty() {
        let log = out.join("invocations.csv");
        let new = !log.exists();
        let mut text = if new {
            String::from("runs,wall_seconds,jobs\n")
        } else {
            String::new()
        };
        text.push_str(&format!("{},{seconds:.1},{jobs}\n", pending.len()));
        use std::io::Write;
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log)
            .and_then(|mut f| f.write_all(text.as_bytes()))
            .map_err(|e| TrainError::io(&log, e))?;
    }
    Ok(Outcome {
        total: runs.len(),
        run_now: pending.len(),
        seconds,
        summaries,
        table,
    })
}

/// Summaries of the finished runs of `exp` under `out`, and the report
/// written from them.
fn report_finished(
    exp: &ExperimentConfig,
    out: &Path,
) -> Result<(BTreeMap<String, RunSummary>, String), TrainError> {
    let summaries: BTreeMap<String, RunSummary> = exp
        .runs()
        .iter()
        .filter_map(|&(o, m, s)| {
            read_summary(&run_dir(out, o, m, s)).map(|r| (run_name(o, m, s), r))
        })
        .collect();
    let table = super::report::write_all(exp, out, &summaries)?;
    Ok((summaries, table))
}

/// Write the report from the runs already finished under `out`, training
/// nothing (for a partial experiment, or while another process trains).
pub fn report_only(exp: &ExperimentConfig, out: &Path) -> Result<Outcome, TrainError> {
    exp.validate()?;
    if !out.join("runs").is_dir() {
        return Err(TrainError::OutputFolder {
            path: out.to_path_buf(),
            reason: "holds no runs to report".into(),
        });
    }
    let (summaries, table) = report_finished(exp, out)?;
    Ok(Outcome {
        total: exp.runs().len(),
        run_now: 0,
        seconds: 0.0,
        summaries,
        table,
    })
}
