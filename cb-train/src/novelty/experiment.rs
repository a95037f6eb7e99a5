//! The static novelty-detection experiment of the paper's Section 5.1.
//!
//! A *unit* is one training set: a target class, a retention ratio `p_t` (the
//! share of the target class's training images kept), for Fig. 4 a distraction
//! type and probability `p_d`, and a seed. Each unit trains every method on its
//! training set and records the mean bonus of the held-out test images of the
//! target class (all corrupted by the unit's distraction, for Fig. 4). Finished
//! units are written to `cells/<key>.json` as they end, and a rerun with the
//! same settings skips them, so a long run can be stopped and resumed. Units run
//! on `jobs` worker threads.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

use crate::data::idx;
use crate::error::TrainError;
use crate::json_file::write_json;
pub use crate::novelty::cells::{CellResult, MethodScore, logged_runs};
use crate::novelty::cells::{log_invocation, read_cell};
pub use crate::novelty::config::{Method, NoveltyConfig, Unit};
pub use crate::novelty::data::Prepared;
use crate::novelty::data::{test_set, training_set};
use crate::novelty::heldout;
use crate::novelty::report;
use crate::novelty::scoring::score_all;
use crate::novelty::summary;

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

/// Run one unit.
pub fn run_unit(
    cfg: &NoveltyConfig,
    data: &Prepared,
    unit: &Unit,
) -> Result<CellResult, TrainError> {
    let t0 = Instant::now();
    let set = training_set(cfg, data, unit)?;
    let test = test_set(data, unit)?;
    let methods = match unit.distraction {
        Some(_) => cfg.methods.clone(),
        None => cfg.fig3_methods(),
    };
    let mut scores = Vec::new();
    for s in score_all(cfg, &methods, unit, &set, &test)? {
        if s.bonuses.iter().any(|b| !b.is_finite()) {
            return Err(TrainError::NonFinite {
                what: "bonus",
                at: format!("{} in {}", s.method.label(), unit.key()),
            });
        }
        let (mean, std) = mean_std(&s.bonuses);
        scores.push(MethodScore {
            method: s.method,
            mean,
            std,
            seconds: s.seconds,
        });
    }
    Ok(CellResult {
        unit: *unit,
        train_images: set.labels.len(),
        target_train_images: set.target_count,
        distracted_train_images: set.distracted,
        test_images: test.len() / data.image_len(),
        scores,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// Run the missing never-seen-class cells ([`heldout`]) and return all of
/// them.
fn run_heldout(
    cfg: &NoveltyConfig,
    data: &Prepared,
    opts: &RunOptions,
) -> Result<Vec<heldout::HeldoutCell>, TrainError> {
    let dir = opts.out.join("heldout");
    std::fs::create_dir_all(&dir).map_err(|e| TrainError::io(&dir, e))?;
    let path = |c: u8, s: u64| dir.join(format!("{}.json", heldout::key(c, s)));
    let read = |p: &std::path::Path| -> Option<heldout::HeldoutCell> {
        crate::json_file::read_finished(p)
    };
    let all: Vec<(u8, u64)> = cfg
        .seeds
        .iter()
        .flat_map(|&s| cfg.heldout_classes.iter().map(move |&c| (c, s)))
        .collect();
    let pending: Vec<(u8, u64)> = all
        .iter()
        .filter(|(c, s)| read(&path(*c, *s)).is_none())
        .copied()
        .collect();
    let bar = crate::progress::bar(
        opts.progress && !pending.is_empty(),
        pending.len() as u64,
        &format!("{} never-seen", cfg.dataset),
        "classes",
    )?;
    crate::workers::for_each(pending.len(), opts.jobs, |i| {
        let (c, s) = pending[i];
        let cell = heldout::run_cell(cfg, data, c, s)?;
        write_json(&path(c, s), &cell)?;
        bar.inc(1);
        Ok::<(), TrainError>(())
    })
    .inspect_err(|_| bar.finish_and_clear())?;
    bar.finish_and_clear();
    Ok(all
        .iter()
        .filter_map(|(c, s)| read(&path(*c, *s)))
        .collect())
}

/// Where and how to run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Folder with the four IDX files.
    pub data_dir: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Worker threads.
    pub jobs: usize,
    /// Show a progress bar.
    pub progress: bool,
}

/// Run (or resume) the experiment, then write the figures, tables and report.
pub fn run(cfg: &NoveltyConfig, opts: &RunOptions) -> Result<summary::Summary, TrainError> {
    cfg.validate()?;
    if opts.jobs == 0 {
        return Err(TrainError::Config("--jobs must be at least 1".into()));
    }
    let data = Prepared::new(&idx::load_dir(&opts.data_dir)?, &opts.data_dir)?;
    let cells = opts.out.join("cells");
    std::fs::create_dir_all(&cells).map_err(|e| TrainError::io(&cells, e))?;
    let _lock = crate::out_lock::OutLock::folder(&opts.out)?;
    let config_path = opts.out.join("config.json");
    if let Ok(text) = std::fs::read_to_string(&config_path) {
        // A config.json of another version does not parse: its cells were
        // computed by other code, so they are not reused either.
        let same = serde_json::from_str::<NoveltyConfig>(&text).is_ok_and(|old| old == *cfg);
        if !same {
            return Err(TrainError::OutputFolder {
                path: opts.out.clone(),
                reason: "holds a run with other settings or of another version; choose another \
                         --out"
                    .into(),
            });
        }
    } else {
        write_json(&config_path, cfg)?;
    }
    let units = cfg.units();
    let pending: Vec<Unit> = units
        .iter()
        .filter(|u| read_cell(&cells.join(format!("{}.json", u.key()))).is_none())
        .copied()
        .collect();
    let t0 = Instant::now();
    let bar = crate::progress::bar(opts.progress, pending.len() as u64, &cfg.dataset, "cells")?;
    bar.set_message(format!("{} already done", units.len() - pending.len()));
    crate::workers::for_each(pending.len(), opts.jobs, |i| {
        let unit = &pending[i];
        let r = run_unit(cfg, &data, unit)?;
        write_json(&cells.join(format!("{}.json", unit.key())), &r)?;
        bar.set_message(format!("last {} {:.1}s", unit.key(), r.seconds));
        bar.inc(1);
        Ok::<(), TrainError>(())
    })
    .inspect_err(|_| bar.finish_and_clear())?;
    bar.finish_and_clear();
    let run_seconds = t0.elapsed().as_secs_f64();
    if !pending.is_empty() {
        log_invocation(&opts.out, pending.len(), run_seconds, opts.jobs)?;
    }
    let heldout = run_heldout(cfg, &data, opts)?;
    let results: BTreeMap<String, CellResult> = units
        .iter()
        .filter_map(|u| read_cell(&cells.join(format!("{}.json", u.key()))).map(|r| (u.key(), r)))
        .collect();
    report::write_all(
        cfg,
        &results,
        &heldout,
        &opts.out,
        run_seconds,
        pending.len(),
    )
}
