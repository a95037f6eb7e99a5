//! Running per-pixel observation statistics, the state the exported
//! observation normaliser is frozen from.

use cb_core::normalise::chan_merge;
use serde::{Deserialize, Serialize};

/// Smallest standard deviation exported: a pixel that never varied in training
/// (an MNIST corner) normalises any change to the clip range instead of
/// dividing by zero.
pub const STD_FLOOR: f64 = 1e-3;

/// Per-pixel running mean and variance (Chan et al.'s batch merge,
/// [`chan_merge`], as OpenAI's `RunningMeanStd` used by RND and CB), over
/// observations of `len` elements.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObsStats {
    /// Per-pixel mean.
    pub mean: Vec<f64>,
    /// Per-pixel population variance.
    pub var: Vec<f64>,
    /// Observations merged (starting from a 1e-4 pseudo-count).
    pub count: f64,
}

impl ObsStats {
    /// Statistics of nothing yet: mean 0, variance 1, count 1e-4.
    pub fn new(len: usize) -> Self {
        Self {
            mean: vec![0.0; len],
            var: vec![1.0; len],
            count: 1e-4,
        }
    }

    /// Number of elements of one observation.
    pub fn len(&self) -> usize {
        self.mean.len()
    }

    /// Whether observations are empty.
    pub fn is_empty(&self) -> bool {
        self.mean.is_empty()
    }

    /// Merge a batch of observations, `batch.len()` a multiple of [`Self::len`].
    pub fn update(&mut self, batch: &[f32]) {
        let len = self.len();
        if len == 0 || batch.is_empty() {
            return;
        }
        let n = (batch.len() / len) as f64;
        let mut bmean = vec![0.0f64; len];
        for obs in batch.chunks_exact(len) {
            for (m, &x) in bmean.iter_mut().zip(obs) {
                *m += f64::from(x);
            }
        }
        bmean.iter_mut().for_each(|m| *m /= n);
        let mut bvar = vec![0.0f64; len];
        for obs in batch.chunks_exact(len) {
            for ((v, &x), m) in bvar.iter_mut().zip(obs).zip(&bmean) {
                let d = f64::from(x) - m;
                *v += d * d;
            }
        }
        bvar.iter_mut().for_each(|v| *v /= n);
        let mut total = self.count;
        for i in 0..len {
            (self.mean[i], self.var[i], total) = chan_merge(
                (self.mean[i], self.var[i], self.count),
                (bmean[i], bvar[i], n),
            );
        }
        self.count = total;
    }

    /// Per-pixel mean as f32.
    pub fn mean_f32(&self) -> Vec<f32> {
        self.mean.iter().map(|&m| m as f32).collect()
    }

    /// Per-pixel standard deviation as f32, floored at [`STD_FLOOR`].
    pub fn std_f32(&self) -> Vec<f32> {
        self.var
            .iter()
            .map(|&v| v.sqrt().max(STD_FLOOR) as f32)
            .collect()
    }

    /// The f32 mean and std the blob will carry, for normalising many batches
    /// without re-deriving them.
    pub fn frozen(&self) -> FrozenStats {
        FrozenStats {
            mean: self.mean_f32(),
            std: self.std_f32(),
        }
    }

    /// `clip((x - mean) / std, -clip, clip)` for a batch (see [`FrozenStats`]).
    pub fn normalise(&self, batch: &[f32], clip: f32) -> Vec<f32> {
        self.frozen().normalise(batch, clip)
    }
}

/// Observation statistics as exported: f32 mean and floored std.
#[derive(Debug, Clone, PartialEq)]
pub struct FrozenStats {
    /// Per-pixel mean.
    pub mean: Vec<f32>,
    /// Per-pixel standard deviation.
    pub std: Vec<f32>,
}

impl FrozenStats {
    /// `clip((x - mean) / std, -clip, clip)` per element of a batch of whole
    /// observations, with the same f32 arithmetic cb-core uses, so trainer and
    /// core see identical inputs.
    pub fn normalise(&self, batch: &[f32], clip: f32) -> Vec<f32> {
        let per_obs = self.mean.iter().zip(&self.std).cycle();
        batch
            .iter()
            .zip(per_obs)
            .map(|(&x, (&m, &s))| ((x - m) / s).clamp(-clip, clip))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_batches_give_the_moments_of_the_whole() {
        let mut s = ObsStats::new(2);
        s.update(&[1.0, 10.0, 3.0, 10.0]);
        s.update(&[5.0, 10.0]);
        assert!((s.mean[0] - 3.0).abs() < 1e-3);
        assert!((s.var[0] - 8.0 / 3.0).abs() < 1e-3);
        // A constant pixel's variance is only the 1e-4 prior's share.
        assert!(s.var[1] < 5e-3, "{}", s.var[1]);
        s.var[1] = 0.0;
        assert_eq!(s.std_f32()[1], STD_FLOOR as f32);
    }
}
