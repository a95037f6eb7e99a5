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
use std::path::{Path, PathBuf};
use std::time::Instant;

use cb_core::blob::Preprocess;
use indicatif::{ProgressBar, ProgressStyle};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng, rngs::StdRng};
use serde::{Deserialize, Serialize};

use crate::data::idx::{self, Dataset};
use crate::error::TrainError;
use crate::export;
use crate::json_file::write_json;
use crate::novelty::distraction::{self, Distraction, DonorPool, Geometry};
use crate::novelty::report;
use crate::novelty::rnd;
use crate::novelty::simhash::{SimHash, SimHashConfig};
use crate::novelty_demo::mnist_compressor;
use crate::train::{self, TrainConfig};

/// A novelty measure under test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Curiosity-Bottleneck: KL of the posterior from the prior.
    Cb,
    /// The CB network trained without the KL term; bonus = summed sigma.
    CbNoKl,
    /// Random Network Distillation: predictor error.
    Rnd,
    /// SimHash counts on BASS features.
    SimHash,
}

impl Method {
    /// All four, in the paper's table order.
    pub const ALL: [Method; 4] = [Self::Cb, Self::CbNoKl, Self::Rnd, Self::SimHash];

    /// Display name, as in the paper.
    pub fn name(self) -> &'static str {
        match self {
            Self::Cb => "CB",
            Self::CbNoKl => "CB-noKL",
            Self::Rnd => "RND",
            Self::SimHash => "SimHash",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = TrainError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "cb" => Ok(Self::Cb),
            "cb-nokl" => Ok(Self::CbNoKl),
            "rnd" => Ok(Self::Rnd),
            "simhash" => Ok(Self::SimHash),
            other => Err(TrainError::Config(format!(
                "unknown method {other:?} (cb, cb-nokl, rnd, simhash)"
            ))),
        }
    }
}

/// Settings of one experiment. Everything here decides the results, so a
/// folder's `config.json` must match for its finished cells to be reused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoveltyConfig {
    /// Data set label (`mnist` or `fashion-mnist`), used in titles.
    pub dataset: String,
    /// Target classes of Fig. 3 (no distraction, CB only).
    pub fig3_targets: Vec<u8>,
    /// Target classes of Fig. 4 (averaged into one heat map per method).
    pub fig4_targets: Vec<u8>,
    /// Retention ratios `p_t`, ascending.
    pub p_t: Vec<f64>,
    /// Distraction probabilities `p_d`, ascending.
    pub p_d: Vec<f64>,
    /// Seeds; results are averaged over them.
    pub seeds: Vec<u64>,
    /// Distraction types of Fig. 4.
    pub distractions: Vec<Distraction>,
    /// Methods of Fig. 4.
    pub methods: Vec<Method>,
    /// Training images drawn per class before the target is thinned (0 = all).
    pub per_class: usize,
    /// Passes over the training set.
    pub epochs: usize,
    /// Images per optimiser step.
    pub batch_size: usize,
    /// Adam learning rate.
    pub lr: f64,
    /// CB's KL weight.
    pub beta: f64,
    /// Observation clip.
    pub clip: f32,
    /// SimHash settings.
    pub simhash: SimHashConfig,
}

impl NoveltyConfig {
    /// Quick mode: a 5 x 5 grid (0.1, 0.3, ..., 0.9), two Fig. 3 classes, one
    /// Fig. 4 class, one seed, 500 training images per class, 10 epochs.
    /// (4 epochs left CB's Fig. 3 curves flat or rising in a trial run on
    /// MNIST; 10 made digit 7's fall monotonically.)
    pub fn quick(dataset: &str) -> Self {
        let odd = vec![0.1, 0.3, 0.5, 0.7, 0.9];
        Self {
            dataset: dataset.into(),
            fig3_targets: vec![3, 7],
            fig4_targets: vec![7],
            p_t: odd.clone(),
            p_d: odd,
            seeds: vec![0],
            distractions: Distraction::ALL.to_vec(),
            methods: Method::ALL.to_vec(),
            per_class: 500,
            epochs: 10,
            batch_size: 64,
            lr: 1e-3,
            beta: crate::loss::DEFAULT_BETA,
            clip: 5.0,
            simhash: SimHashConfig::default(),
        }
    }

    /// Full mode: the paper's 9 x 9 grid (0.1, ..., 0.9), all ten classes in
    /// both figures, three seeds, the whole training set.
    pub fn full(dataset: &str) -> Self {
        let nine: Vec<f64> = (1..=9).map(|i| f64::from(i) / 10.0).collect();
        Self {
            fig3_targets: (0..10).collect(),
            fig4_targets: (0..10).collect(),
            p_t: nine.clone(),
            p_d: nine,
            seeds: vec![0, 1, 2],
            per_class: 0,
            epochs: 10,
            ..Self::quick(dataset)
        }
    }

    /// Check ranges and shapes.
    pub fn validate(&self) -> Result<(), TrainError> {
        let prob = |v: &[f64]| {
            !v.is_empty()
                && v.iter().all(|p| (0.0..=1.0).contains(p))
                && v.windows(2).all(|w| w[0] < w[1])
        };
        if !prob(&self.p_t) || !prob(&self.p_d) {
            return Err(TrainError::Config(
                "p_t and p_d must be non-empty, ascending, within [0, 1]".into(),
            ));
        }
        if self
            .fig3_targets
            .iter()
            .chain(&self.fig4_targets)
            .any(|&t| t > 9)
        {
            return Err(TrainError::Config("target classes must be 0-9".into()));
        }
        if self.seeds.is_empty() || self.epochs == 0 || self.batch_size == 0 {
            return Err(TrainError::Config(
                "seeds, epochs and batch size must be non-empty/positive".into(),
            ));
        }
        let lr_ok = self.lr.is_finite() && self.lr > 0.0;
        let beta_ok = self.beta.is_finite() && self.beta >= 0.0;
        if !lr_ok || !beta_ok {
            return Err(TrainError::Config("lr must be > 0 and beta >= 0".into()));
        }
        if !(self.clip.is_finite() && self.clip > 0.0) {
            return Err(TrainError::Config("clip must be > 0".into()));
        }
        Ok(())
    }

    fn train_config(&self, beta: f64, seed: u64) -> TrainConfig {
        TrainConfig {
            epochs: self.epochs,
            batch_size: self.batch_size,
            lr: self.lr,
            beta,
            seed,
            clip: self.clip,
            progress: false,
        }
    }

    /// Every unit of the experiment, Fig. 3 first.
    pub fn units(&self) -> Vec<Unit> {
        let mut out = Vec::new();
        for &seed in &self.seeds {
            for &target in &self.fig3_targets {
                for &p_t in &self.p_t {
                    out.push(Unit {
                        distraction: None,
                        target,
                        p_t,
                        p_d: 0.0,
                        seed,
                    });
                }
            }
        }
        for &seed in &self.seeds {
            for &d in &self.distractions {
                for &target in &self.fig4_targets {
                    for &p_t in &self.p_t {
                        for &p_d in &self.p_d {
                            out.push(Unit {
                                distraction: Some(d),
                                target,
                                p_t,
                                p_d,
                                seed,
                            });
                        }
                    }
                }
            }
        }
        out
    }
}

/// One training set of the experiment: Fig. 3 when `distraction` is `None`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Unit {
    /// Distraction type (Fig. 4), or none (Fig. 3).
    pub distraction: Option<Distraction>,
    /// Target class.
    pub target: u8,
    /// Retention ratio.
    pub p_t: f64,
    /// Distraction probability (0 for Fig. 3).
    pub p_d: f64,
    /// Seed.
    pub seed: u64,
}

impl Unit {
    /// File-name key.
    pub fn key(&self) -> String {
        match self.distraction {
            None => format!("fig3_t{}_pt{:.2}_s{}", self.target, self.p_t, self.seed),
            Some(d) => format!(
                "fig4_{}_t{}_pt{:.2}_pd{:.2}_s{}",
                d.name(),
                self.target,
                self.p_t,
                self.p_d,
                self.seed
            ),
        }
    }

    fn stream(&self, purpose: u64) -> StdRng {
        // FNV-1a of the key, so every unit and purpose has its own stream.
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in self.key().bytes().chain(purpose.to_le_bytes()) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        StdRng::seed_from_u64(h)
    }
}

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
}

/// Build a unit's training set: `(images, labels, target count, distracted)`.
fn training_set(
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
        return Err(TrainError::Config(format!(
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
fn score(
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
            return Err(TrainError::Config(format!(
                "{} gave a non-finite bonus in {}",
                m.name(),
                unit.key()
            )));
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

/// Append one line per computing invocation to `runs.csv` (cells computed,
/// wall seconds, worker threads), so the wall time of a run that was stopped
/// and resumed, or re-reported, is not lost.
fn log_invocation(out: &Path, cells: usize, seconds: f64, jobs: usize) -> Result<(), TrainError> {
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

fn read_cell(path: &Path) -> Option<CellResult> {
    let text = std::fs::read_to_string(path).ok()?;
    serde_json::from_str(&text).ok()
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
pub fn run(cfg: &NoveltyConfig, opts: &RunOptions) -> Result<report::Summary, TrainError> {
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
            return Err(TrainError::Config(format!(
                "{} holds a run with other settings; choose another --out",
                opts.out.display()
            )));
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
    let bar = if opts.progress {
        let b = ProgressBar::new(pending.len() as u64);
        b.set_style(
            ProgressStyle::with_template(
                "{prefix} [{bar:30}] {pos}/{len} cells {msg} ({elapsed}, eta {eta})",
            )
            .map_err(|_| TrainError::Internal("progress template"))?,
        );
        b.set_prefix(cfg.dataset.clone());
        b.set_message(format!("{} already done", units.len() - pending.len()));
        b
    } else {
        ProgressBar::hidden()
    };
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
    let results: BTreeMap<String, CellResult> = units
        .iter()
        .filter_map(|u| read_cell(&cells.join(format!("{}.json", u.key()))).map(|r| (u.key(), r)))
        .collect();
    report::write_all(cfg, &results, &opts.out, run_seconds, pending.len())
}
