//! The Treasure Hunt experiment (paper Fig. 5): every method x onset x seed,
//! each run in its own folder, skipped by a rerun once its `summary.json`
//! exists; then learning curves and a table.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use treasure_hunt::Onset;

use crate::error::TrainError;
use crate::json_file::write_json;
use crate::rl::config::RlConfig;
use crate::rl::exploration::Method;
use crate::rl::ppo::{self, RunSpec, RunSummary};

/// The experiment's grid and the run settings shared by every cell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExperimentConfig {
    /// Settings of each run (the world's onset is replaced per condition).
    pub rl: RlConfig,
    /// Methods.
    pub methods: Vec<Method>,
    /// Onset conditions.
    pub onsets: Vec<Onset>,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// Refuse settings whose memory estimate is above this many MiB.
    #[serde(default = "default_max_memory")]
    pub max_memory_mib: u64,
    /// Version of what a run computes for given settings; a folder of runs
    /// from another version is refused, not mixed with new runs (2: the
    /// no_std world's noise and one seeding lock for every module).
    #[serde(default = "legacy_format")]
    pub format: u32,
}

/// The current [`ExperimentConfig::format`].
pub const FORMAT: u32 = 2;

fn legacy_format() -> u32 {
    1
}

fn default_max_memory() -> u64 {
    crate::rl::config::DEFAULT_MAX_MEMORY_MIB
}

impl ExperimentConfig {
    /// A pipeline check: every method and both onsets, one seed, 20,480
    /// steps per run, 500-step episodes so that episodes end.
    pub fn smoke(mut rl: RlConfig) -> Self {
        rl.ppo.total_steps = 20_480;
        rl.ppo.obs_norm_steps = 10;
        rl.world.episode_steps = 500;
        Self {
            rl,
            methods: Method::ALL.to_vec(),
            onsets: vec![Onset::MOVEMENT, Onset::LOCATION],
            seeds: vec![0],
            max_memory_mib: default_max_memory(),
            format: FORMAT,
        }
    }

    /// The paper's comparison at this machine's scale: six methods, both
    /// onsets, three seeds (36 runs) with the config's run length.
    pub fn standard(rl: RlConfig) -> Self {
        Self {
            rl,
            methods: Method::ALL.to_vec(),
            onsets: vec![Onset::MOVEMENT, Onset::LOCATION],
            seeds: vec![0, 1, 2],
            max_memory_mib: default_max_memory(),
            format: FORMAT,
        }
    }

    /// The grid's runs, in grid order, each once (a method, onset or seed
    /// given twice would otherwise make two workers write one folder).
    pub fn runs(&self) -> Vec<(Onset, Method, u64)> {
        let mut seen = std::collections::HashSet::new();
        let mut v = Vec::new();
        for &o in &self.onsets {
            for &m in &self.methods {
                for &s in &self.seeds {
                    if seen.insert(run_name(o, m, s)) {
                        v.push((o, m, s));
                    }
                }
            }
        }
        v
    }

    fn validate(&self) -> Result<(), TrainError> {
        self.rl.validate()?;
        if self.methods.is_empty() || self.onsets.is_empty() || self.seeds.is_empty() {
            return Err(TrainError::Config(
                "the experiment needs at least one method, onset and seed".into(),
            ));
        }
        for o in &self.onsets {
            let mut w = self.rl.world;
            w.onset = *o;
            w.validate()?;
        }
        Ok(())
    }
}

/// Folder name of one run.
pub fn run_name(onset: Onset, method: Method, seed: u64) -> String {
    format!("{}-{}-s{seed}", onset.name(), method.name())
}

/// A finished run's summary, if its folder has one.
fn read_summary(dir: &Path) -> Option<RunSummary> {
    let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
    serde_json::from_str(&text).ok()
}

/// Mean and sample standard deviation (0 for one value; NaNs skipped).
pub fn mean_sd(v: &[f32]) -> (f64, f64, usize) {
    let v: Vec<f64> = v
        .iter()
        .filter(|x| x.is_finite())
        .map(|&x| f64::from(x))
        .collect();
    let n = v.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, 0);
    }
    let m = v.iter().sum::<f64>() / n as f64;
    let sd = if n > 1 {
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    (m, sd, n)
}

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
        let old: ExperimentConfig = serde_json::from_str(&text).map_err(|e| TrainError::Data {
            path: config_path.clone(),
            reason: e.to_string(),
        })?;
        if old.rl != exp.rl {
            return Err(TrainError::Config(format!(
                "{} holds runs with other settings; choose another --out",
                out.display()
            )));
        }
        if old.format != exp.format {
            return Err(TrainError::Config(format!(
                "{} holds runs of an older cb-train (format {}, now {}) that would not match new ones; choose another --out",
                out.display(),
                old.format,
                exp.format
            )));
        }
    }
    write_json(&config_path, exp)?;
    let runs = exp.runs();
    let pending: Vec<(Onset, Method, u64)> = runs
        .iter()
        .filter(|(o, m, s)| read_summary(&run_dir(out, *o, *m, *s)).is_none())
        .copied()
        .collect();
    let bar = if progress {
        let b = ProgressBar::new(pending.len() as u64);
        b.set_style(
            ProgressStyle::with_template(
                "treasure-hunt [{bar:30}] {pos}/{len} runs {msg} ({elapsed}, eta {eta})",
            )
            .map_err(|_| TrainError::Internal("progress template"))?,
        );
        b.set_message(format!("{} already done", runs.len() - pending.len()));
        b
    } else {
        ProgressBar::hidden()
    };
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
        let (summary, _) =
            ppo::run(&exp.rl, &spec).map_err(|e| TrainError::Config(format!("run {name}: {e}")))?;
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
        return Err(TrainError::Config(format!(
            "{} holds no runs to report",
            out.display()
        )));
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

/// Folder of a run inside an experiment folder.
pub fn run_dir(out: &Path, onset: Onset, method: Method, seed: u64) -> PathBuf {
    out.join("runs").join(run_name(onset, method, seed))
}
