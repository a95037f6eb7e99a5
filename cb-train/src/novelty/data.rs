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
use crate::paired_order::PairedOrder;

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

/// One unit's training set.
pub(crate) struct TrainingSet {
    /// Images, `n x 784` on the trainer's scale.
    pub images: Vec<f32>,
    /// Their labels.
    pub labels: Vec<u8>,
    /// Their indices in the data set's training split: the keys of the
    /// paired batch order ([`crate::paired_order`]), so every unit of a seed
    /// trains over the images it shares with another in the same order with
    /// the same noise.
    pub keys: Vec<u64>,
    /// Images of the target class kept.
    pub target_count: usize,
    /// Images distracted.
    pub distracted: usize,
}

/// Build a unit's training set.
pub(crate) fn training_set(
    cfg: &NoveltyConfig,
    data: &Prepared,
    unit: &Unit,
) -> Result<TrainingSet, TrainError> {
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
        // Whether and how an image is distracted depends only on the seed
        // and the image, so the distracted images of a smaller p_d are a
        // subset of those of a larger one, distracted the same way.
        let streams = PairedOrder::new(unit.seed ^ 0xD157_0001);
        for ((img, &label), &key) in images.chunks_exact_mut(len).zip(&labels).zip(&chosen) {
            let mut rng = streams.stream(0, key as u64, 2);
            if rng.random::<f64>() < unit.p_d {
                distraction::apply(kind, img, label, &pool, &mut rng)?;
                distracted += 1;
            }
        }
    }
    Ok(TrainingSet {
        images,
        labels,
        keys: chosen.iter().map(|&i| i as u64).collect(),
        target_count,
        distracted,
    })
}

/// The held-out test images of the target class, all corrupted for Fig. 4.
pub(crate) fn test_set(data: &Prepared, unit: &Unit) -> Result<Vec<f32>, TrainError> {
    let len = data.geometry.len();
    let mut out = Vec::new();
    let mut indices = Vec::new();
    for (i, &l) in data.test_labels.iter().enumerate() {
        if l == unit.target {
            out.extend_from_slice(&data.test[i * len..(i + 1) * len]);
            indices.push(i as u64);
        }
    }
    if let Some(kind) = unit.distraction {
        let pool = DonorPool::new(&data.test, &data.test_labels, data.geometry)?;
        // Each test image is corrupted the same way in every cell of a seed
        // and distraction, so the cells of a heat map differ only in the
        // models that score them.
        let streams = PairedOrder::new(unit.seed ^ 0xD157_0002);
        for (img, &key) in out.chunks_exact_mut(len).zip(&indices) {
            let mut rng = streams.stream(0, key, 2);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::novelty::distraction::Distraction;

    fn prepared() -> Prepared {
        let dir =
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/mnist-mini");
        Prepared::new(&crate::data::idx::load_dir(&dir).unwrap(), &dir).unwrap()
    }

    fn unit(p_t: f64, p_d: f64) -> Unit {
        Unit {
            distraction: Some(Distraction::RandomBox),
            target: 7,
            p_t,
            p_d,
            seed: 3,
        }
    }

    /// The images (by key) of `set` and whether each differs from the clean
    /// data set.
    fn distracted_keys(data: &Prepared, set: &TrainingSet) -> Vec<(u64, Vec<f32>)> {
        let len = data.image_len();
        set.keys
            .iter()
            .zip(set.images.chunks_exact(len))
            .filter(|&(&k, img)| img != &data.train[k as usize * len..(k as usize + 1) * len])
            .map(|(&k, img)| (k, img.to_vec()))
            .collect()
    }

    #[test]
    fn cells_of_a_seed_are_nested_in_retention_and_distraction() {
        let data = prepared();
        let cfg = NoveltyConfig {
            per_class: 0,
            ..NoveltyConfig::quick("mnist")
        };
        let small = training_set(&cfg, &data, &unit(0.3, 0.3)).unwrap();
        let large = training_set(&cfg, &data, &unit(0.9, 0.9)).unwrap();
        // The kept images of the smaller p_t are among the larger one's.
        assert!(small.target_count < large.target_count);
        assert!(small.keys.iter().all(|k| large.keys.contains(k)));
        // Every image distracted at p_d 0.3 is distracted at 0.9, the same way.
        let (a, b) = (
            distracted_keys(&data, &small),
            distracted_keys(&data, &large),
        );
        assert!(
            !a.is_empty() && a.len() < b.len(),
            "{} {}",
            a.len(),
            b.len()
        );
        for (k, img) in &a {
            let other = b.iter().find(|(kb, _)| kb == k).map(|(_, i)| i);
            assert_eq!(other, Some(img), "image {k}");
        }
        // The test images are corrupted alike in every cell of the seed.
        let (ta, tb) = (
            test_set(&data, &unit(0.3, 0.3)).unwrap(),
            test_set(&data, &unit(0.9, 0.7)).unwrap(),
        );
        assert_eq!(ta, tb);
        let other_seed = Unit {
            seed: 4,
            ..unit(0.3, 0.3)
        };
        assert_ne!(ta, test_set(&data, &other_seed).unwrap());
    }
}
