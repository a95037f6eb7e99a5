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

use cb_core::blob::Preprocess;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng, rngs::StdRng};

use crate::data::idx::{self, Dataset};
use crate::error::TrainError;
use crate::export;
use crate::json_file::write_json;
pub use crate::novelty::cells::{CellResult, MethodScore, logged_runs};
use crate::novelty::cells::{log_invocation, read_cell};
pub use crate::novelty::config::{Method, NoveltyConfig, Unit};
use crate::novelty::distraction::{self, DonorPool, Geometry};
use crate::novelty::heldout;
use crate::novelty::report;
use crate::novelty::rnd;
use crate::novelty::simhash::SimHash;
use crate::novelty::summary;
use crate::novelty_demo::mnist_compressor;
use crate::train;

/// Data converted once for all units: pixels in [0, 1].
pub struct Prepared {
    train: Vec<f32>,
    train_labels: Vec<u8>,
    test: Vec<f32>,
    test_labels: Vec<u8>,
    geometry: Geometry,
}

impl Prepared {
    /// Convert a loaded data set (from `dir`; its labels were checked on
    /// load).
    pub fn new(data: &Dataset, dir: &std::path::Path) -> Result<Self, TrainError> {
        data.require_image_size(28, 28, dir)?;
        let g = Geometry {
            height: 28,
            width: 28,
        };
        let f = |p: &[u8]| p.iter().map(|&v| f32::from(v) / 255.0).collect::<Vec<_>>();
        Ok(Self {
            train: f(&data.train.images.pixels),
            train_labels: data.train.labels.clone(),
            test: f(&data.test.images.pixels),
            test_labels: data.test.labels.clone(),
            geometry: g,
        })
    }

    /// Every test image (on the trainer's [0, 1] scale) and its label.
    pub fn test_set_all(&self) -> (&[f32], &[u8]) {
        (&self.test, &self.test_labels)
    }
}

/// Build a unit's training set: `(images, labels, target count, distracted)`.
pub(crate) fn training_set(
    cfg: &NoveltyConfig,
    data: &Prepared,
    unit: &Unit,
) -> Result<(Vec<f32>, Vec<u8>, usize, usize), TrainError> {
    let len = data.geometry.len();
    // The per-class subsample depends only on the seed, and the kept target
    // images of a smaller p_t are a subset of those of a larger one, so cells
    // of one seed differ only in what they vary.
    let mut pick = StdRng::seed_from_u64(unit.seed ^ 0x5EED_0001);
    let mut chosen = Vec::new();
    let mut target_count = 0;
    for class in 0..10u8 {
        let mut idx: Vec<usize> = (0..data.train_labels.len())
            .filter(|&i| data.train_labels[i] == class)
            .collect();
        idx.shuffle(&mut pick);
        if cfg.per_class > 0 {
            idx.truncate(cfg.per_class);
        }
        if class == unit.target {
            idx.truncate((idx.len() as f64 * unit.p_t).round() as usize);
            target_count = idx.len();
        }
        chosen.extend(idx);
    }
    chosen.sort_unstable();
    let mut images = Vec::with_capacity(chosen.len() * len);
    let mut labels = Vec::with_capacity(chosen.len());
    for &i in &chosen {
        images.extend_from_slice(&data.train[i * len..(i + 1) * len]);
        labels.push(data.train_labels[i]);
    }
    let mut distracted = 0;
    if let Some(kind) = unit.distraction {
        let clean = images.clone();
        let pool = DonorPool::new(&clean, &labels, data.geometry)?;
        let mut rng = unit.stream(1);
        for (img, &label) in images.chunks_exact_mut(len).zip(&labels) {
            if rng.random_bool(unit.p_d) {
                distraction::apply(kind, img, label, &pool, &mut rng)?;
                distracted += 1;
            }
        }
    }
    Ok((images, labels, target_count, distracted))
}

/// The held-out test images of the target class, all corrupted for Fig. 4.
fn test_set(data: &Prepared, unit: &Unit) -> Result<Vec<f32>, TrainError> {
    let len = data.geometry.len();
    let mut out = Vec::new();
    for (i, &l) in data.test_labels.iter().enumerate() {
        if l == unit.target {
            out.extend_from_slice(&data.test[i * len..(i + 1) * len]);
        }
    }
    if let Some(kind) = unit.distraction {
        let pool = DonorPool::new(&data.test, &data.test_labels, data.geometry)?;
        let mut rng = unit.stream(2);
        for img in out.chunks_exact_mut(len) {
            distraction::apply(kind, img, unit.target, &pool, &mut rng)?;
        }
    }
    if out.is_empty() {
        return Err(TrainError::MissingData(format!(
            "no test images of class {}",
            unit.target
        )));
    }
    Ok(out)
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

fn preprocess(clip: f32) -> Preprocess {
    Preprocess {
        clip,
        ..Preprocess::default()
    }
}

/// Train `method` on a training set and score the test images.
pub(crate) fn score(
    cfg: &NoveltyConfig,
    method: Method,
    unit: &Unit,
    train_set: (&[f32], &[u8]),
    test: &[f32],
) -> Result<Vec<f64>, TrainError> {
    let (images, labels) = train_set;
    let arch = mnist_compressor();
    let len = 28 * 28;
    match method {
        Method::Cb | Method::CbNoKl => {
            let beta = if method == Method::Cb { cfg.beta } else { 0.0 };
            let trained = train::train_classifier(
                &arch,
                images,
                labels,
                10,
                &cfg.train_config(beta, unit.seed),
            )?;
            let bytes =
                export::to_blob(&trained.net, &trained.stats, preprocess(cfg.clip))?.to_bytes()?;
            let model = cb_core::Model::from_bytes(&bytes)?;
            let mut scratch = vec![0.0f32; model.scratch_len()];
            test.chunks_exact(len)
                .map(|x| {
                    let p = model.posterior(x, &mut scratch)?;
                    Ok(f64::from(if method == Method::Cb {
                        p.bonus
                    } else {
                        p.sigma_sum()
                    }))
                })
                .collect()
        }
        Method::Rnd => {
            let trained = rnd::train_rnd(&arch, images, &cfg.train_config(0.0, unit.seed))?;
            let pre = preprocess(cfg.clip);
            let pb = export::to_blob(&trained.predictor, &trained.stats, pre)?.to_bytes()?;
            let tb = export::to_blob(&trained.target, &trained.stats, pre)?.to_bytes()?;
            let (pm, tm) = (
                cb_core::Model::from_bytes(&pb)?,
                cb_core::Model::from_bytes(&tb)?,
            );
            let mut ps = vec![0.0f32; pm.scratch_len()];
            let mut ts = vec![0.0f32; tm.scratch_len()];
            test.chunks_exact(len)
                .map(|x| {
                    let p = pm.infer(x, &mut ps)?.values;
                    let t = tm.infer(x, &mut ts)?.values;
                    let (p, t) = p
                        .zip(t)
                        .ok_or(TrainError::Internal("RND blob without values"))?;
                    let se: f64 = p.iter().zip(t).map(|(a, b)| f64::from(a - b).powi(2)).sum();
                    Ok(se / p.len() as f64)
                })
                .collect()
        }
        Method::Dynamics | Method::None => Err(TrainError::Config(format!(
            "{} is not a static novelty measure",
            method.label()
        ))),
        Method::SimHash => {
            let mut h = SimHash::new(cfg.simhash, 28, 28, unit.seed ^ 0x51A4)?;
            for x in images.chunks_exact(len) {
                h.observe(x)?;
            }
            test.chunks_exact(len).map(|x| h.bonus(x)).collect()
        }
    }
}

/// Run one unit.
pub fn run_unit(
    cfg: &NoveltyConfig,
    data: &Prepared,
    unit: &Unit,
) -> Result<CellResult, TrainError> {
    let t0 = Instant::now();
    let (images, labels, target_train_images, distracted) = training_set(cfg, data, unit)?;
    let test = test_set(data, unit)?;
    let methods: &[Method] = if unit.distraction.is_none() {
        &[Method::Cb]
    } else {
        &cfg.methods
    };
    let mut scores = Vec::new();
    for &m in methods {
        let t = Instant::now();
        let bonuses = score(cfg, m, unit, (&images, &labels), &test)?;
        if bonuses.iter().any(|b| !b.is_finite()) {
            return Err(TrainError::NonFinite {
                what: "bonus",
                at: format!("{} in {}", m.label(), unit.key()),
            });
        }
        let (mean, std) = mean_std(&bonuses);
        scores.push(MethodScore {
            method: m,
            mean,
            std,
            seconds: t.elapsed().as_secs_f64(),
        });
    }
    Ok(CellResult {
        unit: *unit,
        train_images: labels.len(),
        target_train_images,
        distracted_train_images: distracted,
        test_images: test.len() / data.geometry.len(),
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
        serde_json::from_str(&std::fs::read_to_string(p).ok()?).ok()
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
        let old: NoveltyConfig = serde_json::from_str(&text).map_err(|e| TrainError::Data {
            path: config_path.clone(),
            reason: e.to_string(),
        })?;
        if old != *cfg {
            return Err(TrainError::OutputFolder {
                path: opts.out.clone(),
                reason: "holds a run with other settings; choose another --out".into(),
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
