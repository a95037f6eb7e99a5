//! SimHash counting (Tang et al. 2017) on BASS features, the count-based
//! baseline.
//!
//! BASS features: the image is split into cells of `cell x cell` pixels and
//! each cell becomes `floor(bins * mean intensity)` (intensities in [0, 1], a
//! mean of exactly 1 goes to the top bin). The code of an image is
//! `sign(A g(x))` in `{-1, 1}^k` with `A` a fixed `k x d` matrix of `N(0, 1)`
//! entries. Training counts the codes of the training images; the bonus of an
//! image is `beta / sqrt(n + 1)`, with `n` the count of its code in training
//! (the `+ 1` counts the image being scored itself, as the RL version counts a
//! state before scoring it, so an unseen code scores `beta`).

use std::collections::HashMap;

use rand::{SeedableRng, rngs::StdRng};
use rand_distr::{Distribution, StandardNormal};

use crate::error::TrainError;

/// SimHash settings; every key is optional in a settings file.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimHashConfig {
    /// Code length `k` in bits.
    pub bits: usize,
    /// BASS cell side, pixels.
    pub cell: usize,
    /// BASS intensity bins.
    pub bins: u32,
    /// Bonus scale `beta`.
    pub beta: f64,
}

impl Default for SimHashConfig {
    /// k = 16 (the smallest of the paper's {16, ..., 512}: at k = 64 nearly
    /// every 28x28 training image gets a code of its own, so every test
    /// image scores 0.97-1.00, `docs/results/novelty-static.md`), 4x4-pixel
    /// cells (7x7 cells on 28x28 images), 8 bins, beta = 1 (the SDR is
    /// scale-free).
    fn default() -> Self {
        Self {
            bits: 16,
            cell: 4,
            bins: 8,
            beta: 1.0,
        }
    }
}

/// A SimHash counter for images of one geometry.
#[derive(Debug, Clone)]
pub struct SimHash {
    cfg: SimHashConfig,
    height: usize,
    width: usize,
    features: usize,
    projection: Vec<f32>,
    counts: HashMap<Vec<u64>, u32>,
}

impl SimHash {
    /// A counter with a projection drawn from `seed`, for `height x width`
    /// images.
    pub fn new(
        cfg: SimHashConfig,
        height: usize,
        width: usize,
        seed: u64,
    ) -> Result<Self, TrainError> {
        if cfg.bits == 0
            || cfg.cell == 0
            || cfg.bins == 0
            || !cfg.beta.is_finite()
            || cfg.beta <= 0.0
        {
            return Err(TrainError::Config(
                "SimHash bits, cell, bins and beta must be positive".into(),
            ));
        }
        if !height.is_multiple_of(cfg.cell) || !width.is_multiple_of(cfg.cell) {
            return Err(TrainError::Config(format!(
                "BASS cell {} does not divide the {height}x{width} image",
                cfg.cell
            )));
        }
        let features = (height / cfg.cell) * (width / cfg.cell);
        let mut rng = StdRng::seed_from_u64(seed);
        let projection = (0..cfg.bits * features)
            .map(|_| StandardNormal.sample(&mut rng))
            .collect();
        Ok(Self {
            cfg,
            height,
            width,
            features,
            projection,
            counts: HashMap::new(),
        })
    }

    /// BASS features of `image`.
    pub fn bass(&self, image: &[f32]) -> Result<Vec<f32>, TrainError> {
        if image.len() != self.height * self.width {
            return Err(TrainError::InputShape(format!(
                "SimHash on a {}-pixel image, expected {}",
                image.len(),
                self.height * self.width
            )));
        }
        let c = self.cfg.cell;
        let cols = self.width / c;
        let mut out = vec![0.0f32; self.features];
        for (i, f) in out.iter_mut().enumerate() {
            let (cy, cx) = (i / cols, i % cols);
            let mut sum = 0.0f32;
            for y in cy * c..(cy + 1) * c {
                sum += image[y * self.width + cx * c..y * self.width + (cx + 1) * c]
                    .iter()
                    .sum::<f32>();
            }
            let mean = (sum / (c * c) as f32).clamp(0.0, 1.0);
            let bins = self.cfg.bins as f32;
            *f = (bins * mean).floor().min(bins - 1.0);
        }
        Ok(out)
    }

    /// The code of `image`, bit `b` set where `(A g(x))_b > 0`.
    pub fn code(&self, image: &[f32]) -> Result<Vec<u64>, TrainError> {
        let g = self.bass(image)?;
        let mut code = vec![0u64; self.cfg.bits.div_ceil(64)];
        for (b, row) in self.projection.chunks_exact(self.features).enumerate() {
            let dot: f32 = row.iter().zip(&g).map(|(a, x)| a * x).sum();
            if dot > 0.0 {
                code[b / 64] |= 1 << (b % 64);
            }
        }
        Ok(code)
    }

    /// Count `image`'s code.
    pub fn observe(&mut self, image: &[f32]) -> Result<(), TrainError> {
        let code = self.code(image)?;
        *self.counts.entry(code).or_insert(0) += 1;
        Ok(())
    }

    /// Times `image`'s code was observed.
    pub fn count(&self, image: &[f32]) -> Result<u32, TrainError> {
        Ok(self.counts.get(&self.code(image)?).copied().unwrap_or(0))
    }

    /// The bonus `beta / sqrt(n + 1)`.
    pub fn bonus(&self, image: &[f32]) -> Result<f64, TrainError> {
        Ok(self.cfg.beta / (f64::from(self.count(image)?) + 1.0).sqrt())
    }

    /// Distinct codes observed.
    pub fn distinct(&self) -> usize {
        self.counts.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(bits: usize) -> SimHashConfig {
        SimHashConfig {
            bits,
            ..SimHashConfig::default()
        }
    }

    #[test]
    fn bass_bins_cell_means() {
        let h = SimHash::new(cfg(16), 8, 8, 0).unwrap();
        let mut img = vec![0.0f32; 64];
        // Top-left cell all 1 (top bin 7), top-right cell mean 0.3 (bin 2).
        for y in 0..4 {
            for x in 0..4 {
                img[y * 8 + x] = 1.0;
                img[y * 8 + 4 + x] = 0.3;
            }
        }
        assert_eq!(h.bass(&img).unwrap(), vec![7.0, 2.0, 0.0, 0.0]);
    }

    #[test]
    fn counts_decide_the_bonus() {
        let mut h = SimHash::new(cfg(64), 8, 8, 1).unwrap();
        let a = vec![0.9f32; 64];
        let mut b = vec![0.0f32; 64];
        b[..32].fill(1.0);
        for _ in 0..3 {
            h.observe(&a).unwrap();
        }
        assert_eq!(h.count(&a).unwrap(), 3);
        assert!((h.bonus(&a).unwrap() - 0.5).abs() < 1e-12);
        // A different image whose code differs has count 0 and the full bonus.
        assert_ne!(h.code(&a).unwrap(), h.code(&b).unwrap());
        assert_eq!(h.bonus(&b).unwrap(), 1.0);
        // Tiny pixel changes inside a bin keep the code.
        let a2 = vec![0.91f32; 64];
        assert_eq!(h.count(&a2).unwrap(), 3);
        assert_eq!(h.distinct(), 1);
    }

    #[test]
    fn long_codes_use_several_words() {
        let h = SimHash::new(cfg(130), 8, 8, 2).unwrap();
        assert_eq!(h.code(&[0.5; 64]).unwrap().len(), 3);
    }

    #[test]
    fn bad_settings_are_errors() {
        assert!(SimHash::new(cfg(0), 8, 8, 0).is_err());
        assert!(SimHash::new(cfg(16), 9, 8, 0).is_err());
        let h = SimHash::new(cfg(16), 8, 8, 0).unwrap();
        assert!(h.code(&[0.0; 63]).is_err());
    }
}
