//! Never-seen classes, the extreme of rarity (retention 0): for each class
//! as the held-out one, every method trains on the other nine classes and
//! scores the whole test set; the measure is the AUROC of the bonus for
//! "this test image is of the held-out class" against the other classes'
//! test images. One cell per class and seed, `heldout/<key>.json`, resumable
//! like the grid's cells.

use serde::{Deserialize, Serialize};

use crate::error::TrainError;
use crate::novelty::config::{Method, NoveltyConfig, Unit};
use crate::novelty::data::{Prepared, training_set};
use crate::novelty::scoring::score_all;
use crate::stats::auroc;

/// One method's result on one held-out class.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeldoutScore {
    /// The method.
    pub method: Method,
    /// AUROC of its bonus for the held-out class against the others.
    pub auroc: f64,
    /// Mean bonus of the held-out class's test images.
    pub mean_heldout: f64,
    /// Mean bonus of the other classes' test images.
    pub mean_others: f64,
    /// Seconds to train and score.
    pub seconds: f64,
}

/// What one held-out class and seed measured (`heldout/<key>.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeldoutCell {
    /// The held-out class.
    pub class: u8,
    /// The seed.
    pub seed: u64,
    /// Training images (of the nine other classes).
    pub train_images: usize,
    /// One result per method.
    pub scores: Vec<HeldoutScore>,
}

/// The unit of a held-out class: the class as target at retention 0.
pub fn unit(class: u8, seed: u64) -> Unit {
    Unit {
        distraction: None,
        target: class,
        p_t: 0.0,
        p_d: 0.0,
        seed,
    }
}

/// File-name key of a held-out cell.
pub fn key(class: u8, seed: u64) -> String {
    format!("heldout_c{class}_s{seed}")
}

/// Train every method of `cfg` without `class` and score the test set.
pub fn run_cell(
    cfg: &NoveltyConfig,
    data: &Prepared,
    class: u8,
    seed: u64,
) -> Result<HeldoutCell, TrainError> {
    let u = unit(class, seed);
    let set = training_set(cfg, data, &u)?;
    let (test, test_labels) = data.test_set_all();
    let mut scores = Vec::new();
    for s in score_all(cfg, &cfg.methods, &u, &set, test)? {
        let (m, bonuses) = (s.method, s.bonuses);
        if let Some(i) = bonuses.iter().position(|b| !b.is_finite()) {
            return Err(TrainError::NonFinite {
                what: "bonus",
                at: format!("{} on test image {i} in {}", m.label(), key(class, seed)),
            });
        }
        let pick = |want: bool| -> Vec<f64> {
            bonuses
                .iter()
                .zip(test_labels)
                .filter(|(_, l)| (**l == class) == want)
                .map(|(b, _)| *b)
                .collect()
        };
        let (held, others) = (pick(true), pick(false));
        if held.is_empty() {
            return Err(TrainError::MissingData(format!(
                "no test images of class {class}"
            )));
        }
        scores.push(HeldoutScore {
            method: m,
            auroc: auroc(&held, &others),
            mean_heldout: crate::stats::mean_or_nan(&held),
            mean_others: crate::stats::mean_or_nan(&others),
            seconds: s.seconds,
        });
    }
    Ok(HeldoutCell {
        class,
        seed,
        train_images: set.labels.len(),
        scores,
    })
}

/// One method's AUROC over the held-out classes: mean and sd over classes
/// of the per-class mean over seeds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HeldoutSummary {
    /// The method.
    pub method: Method,
    /// Mean AUROC over classes.
    pub mean: f64,
    /// Sample sd over classes.
    pub sd: f64,
    /// Classes with a result.
    pub classes: usize,
}

/// The per-method summary of `cells` (empty when no class is held out).
pub fn summarise(cfg: &NoveltyConfig, cells: &[HeldoutCell]) -> Vec<HeldoutSummary> {
    if cfg.heldout_classes.is_empty() {
        return Vec::new();
    }
    cfg.methods
        .iter()
        .map(|&m| {
            let per_class: Vec<f32> = cfg
                .heldout_classes
                .iter()
                .filter_map(|&c| {
                    let v: Vec<f64> = cells
                        .iter()
                        .filter(|cell| cell.class == c)
                        .flat_map(|cell| cell.scores.iter().filter(|s| s.method == m))
                        .map(|s| s.auroc)
                        .collect();
                    crate::stats::mean(&v).map(|x| x as f32)
                })
                .collect();
            let (mean, sd, classes) = crate::stats::mean_sd(&per_class);
            HeldoutSummary {
                method: m,
                mean,
                sd,
                classes,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cell(class: u8, seed: u64, auroc: f64) -> HeldoutCell {
        HeldoutCell {
            class,
            seed,
            train_images: 0,
            scores: vec![HeldoutScore {
                method: Method::Cb,
                auroc,
                mean_heldout: 0.0,
                mean_others: 0.0,
                seconds: 0.0,
            }],
        }
    }

    #[test]
    fn classes_are_averaged_over_seeds_then_summarised() {
        let cfg = NoveltyConfig {
            methods: vec![Method::Cb],
            heldout_classes: vec![1, 2],
            ..NoveltyConfig::quick("mnist")
        };
        // class 1: seeds 0.6 and 0.8 -> 0.7; class 2: 0.9
        let cells = [cell(1, 0, 0.6), cell(1, 1, 0.8), cell(2, 0, 0.9)];
        let s = summarise(&cfg, &cells);
        assert_eq!(s.len(), 1);
        assert_eq!(s[0].classes, 2);
        assert!((s[0].mean - 0.8).abs() < 1e-6, "{s:?}");
        assert!((s[0].sd - 0.02f64.sqrt()).abs() < 1e-6, "{s:?}");
        // nothing held out: no table at all
        let none = NoveltyConfig {
            heldout_classes: Vec::new(),
            ..cfg
        };
        assert!(summarise(&none, &cells).is_empty());
    }
}
