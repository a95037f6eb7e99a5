//! The static novelty experiment's settings: the methods under test, the
//! grid of units (target class x retention x distraction x seed) and the
//! training settings, with their validation.

use serde::{Deserialize, Serialize};

use crate::error::TrainError;
use crate::novelty::distraction::Distraction;
use crate::novelty::simhash::SimHashConfig;
use crate::train::TrainConfig;

pub use crate::method::Method;

/// Passes over the training set in every mode: with [`DEFAULT_LR`], about
/// 2,200 Adam steps on 500 images per class, enough for the compressor's
/// codes to approach the VIB optimum (`docs/results/novelty-cause.md`: at
/// fewer steps the KL is dominated by slack that carries no rarity).
pub const DEFAULT_EPOCHS: usize = 30;

/// Adam's learning rate: 3e-3 reaches in 20 epochs what 1e-3 reaches in 30
/// (`docs/results/novelty-probe/lr-fast.md`).
pub const DEFAULT_LR: f64 = 3e-3;

/// Settings of one experiment. Everything here decides the results, so a
/// folder's `config.json` must match for its finished cells to be reused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NoveltyConfig {
    /// Data set label (`mnist` or `fashion-mnist`), used in titles.
    pub dataset: String,
    /// Target classes of Fig. 3 (no distraction, CB only).
    pub fig3_targets: Vec<u8>,
    /// Retention ratios `p_t` of Fig. 3, ascending.
    pub fig3_p_t: Vec<f64>,
    /// Seeds of Fig. 3; its curves are averaged over them.
    pub fig3_seeds: Vec<u64>,
    /// Target classes of Fig. 4 (averaged into one heat map per method).
    pub fig4_targets: Vec<u8>,
    /// Retention ratios `p_t` of Fig. 4, ascending.
    pub p_t: Vec<f64>,
    /// Distraction probabilities `p_d` of Fig. 4, ascending.
    pub p_d: Vec<f64>,
    /// Seeds of Fig. 4 (and Table 1) and of the never-seen classes; results
    /// are averaged over them.
    pub seeds: Vec<u64>,
    /// Distraction types of Fig. 4.
    pub distractions: Vec<Distraction>,
    /// Methods of Fig. 4 and of the never-seen classes.
    pub methods: Vec<Method>,
    /// Classes held out whole (retention 0), one at a time, for the
    /// never-seen-class AUROC ([`crate::novelty::heldout`]).
    #[serde(default)]
    pub heldout_classes: Vec<u8>,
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
    /// Fig. 4 class, one seed, 500 training images per class.
    pub fn quick(dataset: &str) -> Self {
        let odd = vec![0.1, 0.3, 0.5, 0.7, 0.9];
        Self {
            dataset: dataset.into(),
            fig3_targets: vec![3, 7],
            fig3_p_t: odd.clone(),
            fig3_seeds: vec![0],
            fig4_targets: vec![7],
            p_t: odd.clone(),
            p_d: odd,
            seeds: vec![0],
            distractions: Distraction::ALL.to_vec(),
            methods: Method::STATIC.to_vec(),
            heldout_classes: (0..10).collect(),
            per_class: 500,
            epochs: DEFAULT_EPOCHS,
            batch_size: 64,
            lr: DEFAULT_LR,
            beta: crate::novelty_demo::DEFAULT_BETA,
            clip: 5.0,
            simhash: SimHashConfig::default(),
        }
    }

    /// Paper mode: Fig. 3 as the paper measured it (all ten classes, the
    /// nine retention ratios 0.1, ..., 0.9, five seeds), Table 1 on quick
    /// mode's 5 x 5 grid of class 7 with three seeds, and the never-seen
    /// classes with three seeds; 500 training images per class.
    pub fn paper(dataset: &str) -> Self {
        let nine: Vec<f64> = (1..=9).map(|i| f64::from(i) / 10.0).collect();
        Self {
            fig3_targets: (0..10).collect(),
            fig3_p_t: nine,
            fig3_seeds: (0..5).collect(),
            seeds: vec![0, 1, 2],
            ..Self::quick(dataset)
        }
    }

    /// Full mode: the paper's 9 x 9 grid (0.1, ..., 0.9), all ten classes in
    /// both figures, three seeds, the whole training set.
    pub fn full(dataset: &str) -> Self {
        let nine: Vec<f64> = (1..=9).map(|i| f64::from(i) / 10.0).collect();
        Self {
            fig3_targets: (0..10).collect(),
            fig3_p_t: nine.clone(),
            fig3_seeds: vec![0, 1, 2],
            fig4_targets: (0..10).collect(),
            p_t: nine.clone(),
            p_d: nine,
            seeds: vec![0, 1, 2],
            per_class: 0,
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
        if !prob(&self.p_t) || !prob(&self.p_d) || !prob(&self.fig3_p_t) {
            return Err(TrainError::Config(
                "p_t and p_d must be non-empty, ascending, within [0, 1]".into(),
            ));
        }
        if self
            .fig3_targets
            .iter()
            .chain(&self.fig4_targets)
            .chain(&self.heldout_classes)
            .any(|&t| t > 9)
        {
            return Err(TrainError::Config("target classes must be 0-9".into()));
        }
        if let Some(m) = self
            .methods
            .iter()
            .find(|m| !Method::STATIC_ACCEPTED.contains(m))
        {
            return Err(TrainError::Config(format!(
                "{} is not a static novelty measure (the static experiment has {})",
                m.key(),
                Method::STATIC_ACCEPTED.map(Method::key).join(", ")
            )));
        }
        if self.seeds.is_empty()
            || self.fig3_seeds.is_empty()
            || self.epochs == 0
            || self.batch_size == 0
        {
            return Err(TrainError::Config(
                "seeds, epochs and batch size must be non-empty/positive".into(),
            ));
        }
        let repeated = |v: &[u64]| v.iter().enumerate().any(|(i, s)| v[..i].contains(s));
        if repeated(&self.seeds) || repeated(&self.fig3_seeds) {
            return Err(TrainError::Config("a seed is listed twice".into()));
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

    /// The trainer settings of one method at `beta` with `seed`.
    pub(crate) fn train_config(&self, beta: f64, seed: u64) -> TrainConfig {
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

    /// The methods of the Fig. 3 cells: CB (the paper's figure) always, then
    /// CB-sigma, CB-mix and CB-agg when they are among `methods` (read from
    /// the same compressor).
    pub fn fig3_methods(&self) -> Vec<Method> {
        let mut v = vec![Method::Cb];
        for m in [Method::CbSigma, Method::CbMix, Method::CbAgg] {
            if self.methods.contains(&m) {
                v.push(m);
            }
        }
        v
    }

    /// Every unit of the experiment, Fig. 3 first.
    pub fn units(&self) -> Vec<Unit> {
        let mut out = Vec::new();
        for &seed in &self.fig3_seeds {
            for &target in &self.fig3_targets {
                for &p_t in &self.fig3_p_t {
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
}
