//! Running mean and variance, merged batch by batch.

use serde::{Deserialize, Serialize};

/// Running mean and (population) variance of a scalar stream, updated with whole
/// batches by Chan et al.'s parallel formula, as OpenAI's `RunningMeanStd` (the
/// one RND and CB use) does. State is three f64, so it serialises in a few bytes
/// and can be persisted across reboots.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    mean: f64,
    var: f64,
    count: f64,
}

/// Chan et al.'s parallel merge of two sets of moments, each `(mean,
/// population variance, count)`: the moments of their union. The one copy of
/// the formula, used by [`RunningMeanStd`] and by the trainer's per-pixel
/// observation statistics (so the trainer and the core merge identically).
pub fn chan_merge(a: (f64, f64, f64), b: (f64, f64, f64)) -> (f64, f64, f64) {
    let ((mean, var, count), (b_mean, b_var, b_count)) = (a, b);
    let total = count + b_count;
    let delta = b_mean - mean;
    let m2 = var * count + b_var * b_count + delta * delta * count * b_count / total;
    (mean + delta * b_count / total, m2 / total, total)
}

impl Default for RunningMeanStd {
    fn default() -> Self {
        Self::new()
    }
}

impl RunningMeanStd {
    /// Empty statistics. Like OpenAI's, the count starts at a tiny `1e-4`
    /// pseudo-observation with mean 0 and variance 1, so the std is defined
    /// before the first update and the first batch dominates at once.
    pub const fn new() -> Self {
        Self {
            mean: 0.0,
            var: 1.0,
            count: 1e-4,
        }
    }

    /// Merge one batch of samples. An empty batch changes nothing; non-finite
    /// samples are the caller's to keep out (they would poison the state).
    pub fn update(&mut self, batch: &[f32]) {
        if batch.is_empty() {
            return;
        }
        let n = batch.len() as f64;
        let mean = batch.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
        let var = batch
            .iter()
            .map(|&x| {
                let d = f64::from(x) - mean;
                d * d
            })
            .sum::<f64>()
            / n;
        self.merge(mean, var, n);
    }

    /// Merge precomputed batch moments (mean, population variance, count).
    pub fn merge(&mut self, batch_mean: f64, batch_var: f64, batch_count: f64) {
        let (mean, var, count) = chan_merge(
            (self.mean, self.var, self.count),
            (batch_mean, batch_var, batch_count),
        );
        *self = Self { mean, var, count };
    }

    /// Current mean.
    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// Current population variance.
    pub fn var(&self) -> f64 {
        self.var
    }

    /// Current standard deviation.
    pub fn std(&self) -> f64 {
        libm::sqrt(self.var)
    }

    /// Number of samples merged so far (plus the initial `1e-4`).
    pub fn count(&self) -> f64 {
        self.count
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batches_merge_to_the_moments_of_the_whole() {
        let xs: [f32; 10] = [1.0, 2.0, 4.0, -3.0, 0.5, 7.0, 2.0, 2.0, -1.0, 9.0];
        let mut split = RunningMeanStd::new();
        split.update(&xs[..3]);
        split.update(&xs[3..4]);
        split.update(&xs[4..]);
        let mut whole = RunningMeanStd::new();
        whole.update(&xs);
        let mean = xs.iter().map(|&x| f64::from(x)).sum::<f64>() / 10.0;
        let var = xs
            .iter()
            .map(|&x| (f64::from(x) - mean).powi(2))
            .sum::<f64>()
            / 10.0;
        for s in [split, whole] {
            // The 1e-4 prior shifts the moments by O(1e-5).
            assert!((s.mean() - mean).abs() < 1e-4, "{} vs {mean}", s.mean());
            assert!((s.var() - var).abs() < 1e-3, "{} vs {var}", s.var());
        }
        assert!((split.mean() - whole.mean()).abs() < 1e-12);
        assert!((split.var() - whole.var()).abs() < 1e-9);
    }

    #[test]
    fn empty_batch_is_a_no_op() {
        let mut s = RunningMeanStd::new();
        s.update(&[3.0, 5.0]);
        let before = s;
        s.update(&[]);
        assert_eq!(s, before);
    }
}
