//! Why CB's bonus does or does not track rarity, measured: train the demo's
//! setting (one digit made rare in MNIST) over a grid of settings and seeds,
//! and read the same trained posterior in several ways on the held-out test
//! set. Each reading is scored by the rare digit's rank among the ten (by
//! mean score) and by the AUROC of "this test image is the rare digit"
//! against all the others.
//!
//! The readings ([`Reading`]):
//! - `kl`: CB's bonus, `KL[p(Z|x) || N(0, I)]` (cb-core's);
//! - `kl-mu` and `kl-sigma`: its two parts, `0.5 sum mu^2` and
//!   `0.5 sum (sigma^2 - ln sigma^2 - 1)`;
//! - `sigma-sum`: CB-noKL's bonus;
//! - `kl-marginal`: the KL to the learned marginal `r(Z)` of the training
//!   codes ([`crate::marginal`]), which removes the free scale and offset a
//!   linear decoder leaves in each latent dimension;
//! - `kl-means-fit`: the KL to a Gaussian fitted to the training images'
//!   posterior means alone (narrower than the aggregate posterior);
//! - `kl-mixture` and `kl-mixture-var`: the KL to a mixture marginal with
//!   one Gaussian per training label ([`crate::marginal::ClassMixture`]), as
//!   its upper bound and as its variational approximation, and
//!   `kl-mixture-equal`, the bound with equal weights (the distance to the
//!   labels' clusters without the rarity of a label);
//! - `kl-aggregate`: the KL to the aggregate posterior of the training codes
//!   ([`crate::marginal::AggregatePosterior`]), the `r(Z)` that makes the
//!   paper's bound tight.
//!
//! Also recorded per run: the training codes' mean `E[mu_k^2 + sigma_k^2]`
//! over dimensions (1 at the optimum of the VIB loss for a linear decoder),
//! and the mean KL of the training images.
//!
//! Results are one JSON file per run under `runs/` (a rerun skips those
//! present), then `runs.csv` and `summary.md` with the mean and sd over
//! seeds ([`super::probe_report`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::data::idx::{self, Dataset};
use crate::error::TrainError;
use crate::export;
use crate::json_file::write_json;
use crate::marginal::{AggregateFit, ClassMixtureFit, MarginalFit};
use crate::novelty_demo::{RareSubset, mnist_compressor_with_latent, rare_subset};
use crate::stats::separation;
use crate::train::{self, TrainConfig};

/// A way to read a posterior as a novelty score.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Reading {
    /// `KL[p(Z|x) || N(0, I)]`: CB's bonus.
    Kl,
    /// `0.5 sum_k mu_k^2`: the part of the KL from the posterior mean.
    KlMu,
    /// `0.5 sum_k (sigma_k^2 - ln sigma_k^2 - 1)`: the part from its spread.
    KlSigma,
    /// `sum_k sigma_k`: CB-noKL's bonus.
    SigmaSum,
    /// `KL[p(Z|x) || r(Z)]`, `r` the moment-matched marginal of the
    /// training codes.
    KlMarginal,
    /// `KL[p(Z|x) || r(Z)]`, `r` the Gaussian fitted to the training
    /// images' posterior means alone.
    KlMeansFit,
    /// The upper bound `min_y KL[p(Z|x) || N_y] - ln pi_y` of the KL to the
    /// class mixture of the training codes.
    KlMixture,
    /// The variational approximation of the same KL.
    KlMixtureVar,
    /// The upper bound with every label's weight equal.
    KlMixtureEqual,
    /// The variational approximation of the KL to the aggregate posterior
    /// of the training codes.
    KlAggregate,
}

impl Reading {
    /// All readings, in table order.
    pub const ALL: [Reading; 10] = [
        Reading::Kl,
        Reading::KlMu,
        Reading::KlSigma,
        Reading::SigmaSum,
        Reading::KlMarginal,
        Reading::KlMeansFit,
        Reading::KlMixture,
        Reading::KlMixtureVar,
        Reading::KlMixtureEqual,
        Reading::KlAggregate,
    ];

    /// Name in files and tables.
    pub fn key(self) -> &'static str {
        match self {
            Reading::Kl => "kl",
            Reading::KlMu => "kl-mu",
            Reading::KlSigma => "kl-sigma",
            Reading::SigmaSum => "sigma-sum",
            Reading::KlMarginal => "kl-marginal",
            Reading::KlMeansFit => "kl-means-fit",
            Reading::KlMixture => "kl-mixture",
            Reading::KlMixtureVar => "kl-mixture-var",
            Reading::KlMixtureEqual => "kl-mixture-equal",
            Reading::KlAggregate => "kl-aggregate",
        }
    }
}

/// The grid and the data.
#[derive(Debug, Clone, PartialEq)]
pub struct ProbeConfig {
    /// Folder with the four MNIST IDX files.
    pub data_dir: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// The digit made rare.
    pub rare: u8,
    /// Share of its training images kept.
    pub retain: f64,
    /// Training images used (first N, before dropping).
    pub train_size: usize,
    /// Seeds (the same seed gives the same data subset, initial weights and
    /// batch order in every setting).
    pub seeds: Vec<u64>,
    /// KL weights beta.
    pub betas: Vec<f64>,
    /// Epochs.
    pub epochs: Vec<usize>,
    /// Latent sizes K.
    pub latents: Vec<u16>,
    /// Adam learning rates.
    pub lrs: Vec<f64>,
    /// Runs trained at once.
    pub jobs: usize,
    /// Show progress bars.
    pub progress: bool,
}

/// One point of the grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Setting {
    /// KL weight.
    pub beta: f64,
    /// Epochs.
    pub epochs: usize,
    /// Latent size.
    pub latent: u16,
    /// Learning rate.
    pub lr: f64,
    /// Seed.
    pub seed: u64,
}

impl Setting {
    /// File name of the run (and key of its settings without the seed).
    pub fn key(&self) -> String {
        format!("{}-s{}", self.group(), self.seed)
    }

    /// The settings without the seed: runs that differ only by seed.
    pub fn group(&self) -> String {
        format!(
            "beta{:e}-ep{}-k{}-lr{:e}",
            self.beta, self.epochs, self.latent, self.lr
        )
    }
}

/// How one reading did in one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReadingResult {
    /// The reading.
    pub reading: Reading,
    /// Rank of the rare digit among the ten by mean score (1 = highest).
    pub rare_rank: usize,
    /// AUROC of the score for "rare digit" against all other test digits.
    pub auroc: f64,
    /// Mean score of each digit's test images.
    pub mean_by_class: Vec<f64>,
}

/// One run of the grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProbeRun {
    /// Its settings.
    pub setting: Setting,
    /// Training images.
    pub train_images: usize,
    /// Of them, of the rare digit.
    pub rare_train_images: usize,
    /// Mean KL to `N(0, I)` of the training images (nats).
    pub train_kl: f64,
    /// Mean over dimensions of `E[mu_k^2 + sigma_k^2]` on the training
    /// images.
    pub second_moment: f64,
    /// Each reading's result.
    pub readings: Vec<ReadingResult>,
    /// Wall seconds (training and scoring).
    pub seconds: f64,
}

impl ProbeConfig {
    /// Every run of the grid.
    pub fn settings(&self) -> Vec<Setting> {
        let mut out = Vec::new();
        for &beta in &self.betas {
            for &epochs in &self.epochs {
                for &latent in &self.latents {
                    for &lr in &self.lrs {
                        for &seed in &self.seeds {
                            out.push(Setting {
                                beta,
                                epochs,
                                latent,
                                lr,
                                seed,
                            });
                        }
                    }
                }
            }
        }
        out
    }

    /// Check the settings before any work.
    pub fn validate(&self) -> Result<(), TrainError> {
        let bad = |m: &str| Err(TrainError::Config(m.to_string()));
        if self.rare > 9 {
            return bad("--rare must be a digit 0-9");
        }
        if !(0.0..=1.0).contains(&self.retain) {
            return bad("--retain must be in [0, 1]");
        }
        if self.seeds.is_empty()
            || self.betas.is_empty()
            || self.epochs.is_empty()
            || self.latents.is_empty()
            || self.lrs.is_empty()
        {
            return bad("every grid axis needs at least one value");
        }
        if self.betas.iter().any(|b| !(b.is_finite() && *b >= 0.0))
            || self.lrs.iter().any(|l| !(l.is_finite() && *l > 0.0))
            || self.epochs.contains(&0)
            || self.latents.contains(&0)
        {
            return bad("beta >= 0, lr > 0, epochs and latent sizes >= 1");
        }
        if self.jobs == 0 {
            return bad("--jobs must be at least 1");
        }
        Ok(())
    }
}

/// The rare digit's rank and AUROC under one reading, from its scores by class.
fn reading_result(
    reading: Reading,
    by_class: &[Vec<f64>],
    rare: usize,
) -> Result<ReadingResult, TrainError> {
    let s = separation(by_class, rare).ok_or(TrainError::Internal("rare class out of range"))?;
    Ok(ReadingResult {
        reading,
        rare_rank: s.rank,
        auroc: s.auroc,
        mean_by_class: s.mean_by_class,
    })
}

/// Train and score one setting.
pub fn run_one(cfg: &ProbeConfig, data: &Dataset, s: &Setting) -> Result<ProbeRun, TrainError> {
    let t0 = Instant::now();
    let arch = mnist_compressor_with_latent(s.latent);
    let RareSubset {
        images,
        labels,
        rare_kept,
    } = rare_subset(&data.train, cfg.train_size, cfg.rare, cfg.retain, s.seed);
    let tc = TrainConfig {
        epochs: s.epochs,
        lr: s.lr,
        beta: s.beta,
        seed: s.seed,
        progress: false,
        ..TrainConfig::default()
    };
    let trained = train::train_classifier(&arch, &images, &labels, 10, &tc)?;
    let pre = cb_core::blob::Preprocess {
        clip: tc.clip,
        ..cb_core::blob::Preprocess::default()
    };
    let bytes = export::to_blob(&trained.net, &trained.stats, pre)?.to_bytes()?;
    let model = cb_core::Model::from_bytes(&bytes)?;
    let mut scratch = vec![0.0f32; model.scratch_len()];

    // The training codes: the learned marginal and the second moment.
    let k = usize::from(s.latent);
    let mut fit = MarginalFit::new(k);
    let mut mixture_fit = ClassMixtureFit::new(k, 10);
    let (mut kl_sum, mut second) = (0.0f64, 0.0f64);
    let n_train = labels.len();
    let mut aggregate_fit = AggregateFit::new(k);
    for (x, &y) in images.chunks_exact(28 * 28).zip(&labels) {
        // the subset is on the trainer's [0, 1] scale, which cb-core takes
        let p = model.posterior(x, &mut scratch)?;
        aggregate_fit.add(p.mu, p.sigma);
        fit.add(p.mu, p.sigma);
        if !mixture_fit.add(usize::from(y), p.mu, p.sigma) {
            return Err(TrainError::Internal("a training label outside 0-9"));
        }
        kl_sum += f64::from(p.bonus);
        second +=
            p.mu.iter()
                .zip(p.sigma)
                .map(|(&m, &g)| f64::from(m * m + g * g))
                .sum::<f64>();
    }
    let none = || TrainError::MissingData("no training images".into());
    let marginal = fit.fit().ok_or_else(none)?;
    let means_fit = fit.fit_means().ok_or_else(none)?;
    let mixture = mixture_fit.fit().ok_or_else(none)?;
    let equal = mixture.equal_weights();
    let aggregate = aggregate_fit.fit().ok_or_else(none)?;

    let test = &data.test;
    let mut scores: BTreeMap<Reading, Vec<Vec<f64>>> = Reading::ALL
        .iter()
        .map(|&r| (r, vec![Vec::new(); 10]))
        .collect();
    for i in 0..test.images.count {
        let p = model.posterior(test.images.image(i), &mut scratch)?;
        let class = usize::from(test.labels[i]);
        let values = [
            (Reading::Kl, f64::from(p.bonus)),
            (Reading::KlMu, f64::from(p.kl_mean_part())),
            (Reading::KlSigma, f64::from(p.kl_variance_part())),
            (Reading::SigmaSum, f64::from(p.sigma_sum())),
            (Reading::KlMarginal, marginal.kl(p.mu, p.sigma)),
            (Reading::KlMeansFit, means_fit.kl(p.mu, p.sigma)),
            (Reading::KlMixture, mixture.kl_bound(p.mu, p.sigma)),
            (Reading::KlMixtureVar, mixture.kl_variational(p.mu, p.sigma)),
            (Reading::KlMixtureEqual, equal.kl_bound(p.mu, p.sigma)),
            (
                Reading::KlAggregate,
                aggregate.kl_variational(p.mu, p.sigma),
            ),
        ];
        for (r, v) in values {
            if !v.is_finite() {
                return Err(TrainError::NonFinite {
                    what: "score",
                    at: format!("{} of test image {i} in {}", r.key(), s.key()),
                });
            }
            scores
                .get_mut(&r)
                .and_then(|c| c.get_mut(class))
                .ok_or(TrainError::Internal("a test label outside 0-9"))?
                .push(v);
        }
    }
    let rare = usize::from(cfg.rare);
    Ok(ProbeRun {
        setting: *s,
        train_images: n_train,
        rare_train_images: rare_kept,
        train_kl: kl_sum / n_train.max(1) as f64,
        second_moment: second / (n_train.max(1) * k) as f64,
        readings: scores
            .iter()
            .map(|(&r, by_class)| reading_result(r, by_class, rare))
            .collect::<Result<_, _>>()?,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

fn run_path(out: &Path, s: &Setting) -> PathBuf {
    out.join("runs").join(format!("{}.json", s.key()))
}

fn read_run(path: &Path) -> Option<ProbeRun> {
    crate::json_file::read_finished(path)
}

/// Run the grid's missing runs and return every finished run (the
/// command writes `runs.csv` and `summary.md` from them, see
/// [`super::probe_report`]).
pub fn run(cfg: &ProbeConfig) -> Result<Vec<ProbeRun>, TrainError> {
    cfg.validate()?;
    let _lock = crate::out_lock::OutLock::folder(&cfg.out)?;
    let data = idx::load_dir(&cfg.data_dir)?;
    data.require_image_size(28, 28, &cfg.data_dir)?;
    let settings = cfg.settings();
    let pending: Vec<Setting> = settings
        .iter()
        .filter(|s| read_run(&run_path(&cfg.out, s)).is_none())
        .copied()
        .collect();
    std::fs::create_dir_all(cfg.out.join("runs")).map_err(|e| TrainError::io(&cfg.out, e))?;
    let bar = crate::progress::bar(cfg.progress, pending.len() as u64, "probe", "runs")?;
    bar.set_message(format!("{} already done", settings.len() - pending.len()));
    crate::workers::for_each(pending.len(), cfg.jobs, |i| {
        let s = &pending[i];
        let r = run_one(cfg, &data, s)?;
        write_json(&run_path(&cfg.out, s), &r)?;
        bar.set_message(format!("last {} {:.0}s", s.key(), r.seconds));
        bar.inc(1);
        Ok::<(), TrainError>(())
    })?;
    bar.finish_and_clear();
    let runs: Vec<ProbeRun> = settings
        .iter()
        .filter_map(|s| read_run(&run_path(&cfg.out, s)))
        .collect();
    Ok(runs)
}
