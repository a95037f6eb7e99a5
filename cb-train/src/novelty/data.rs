//! The static experiment's data: the data set converted once to the
//! trainer's [0, 1] scale ([`Prepared`]), each unit's training set (the
//! target class thinned to `p_t`, distracted with probability `p_d`) and its
//! held-out test images.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng, rngs::StdRng};

use crate::data::idx::Dataset;
use crate::error::TrainError;
use crate::novelty::config::{NoveltyConfig, Unit};
use crate::novelty::distraction::{self, DonorPool, Geometry};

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

    /// Pixels per image.
    pub fn image_len(&self) -> usize {
        self.geometry.len()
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
pub(crate) fn test_set(data: &Prepared, unit: &Unit) -> Result<Vec<f32>, TrainError> {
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
