//! Batch order and sampling noise that depend on each example's *key*, not
//! on its position in the training set, so that runs on training sets that
//! differ only in which examples they hold follow one training path.
//!
//! The static experiment trains one model per retention ratio `p_t` (and
//! distraction probability `p_d`) and compares their bonuses. With a plain
//! shuffle of `0..n` the batch order and the reparameterisation noise
//! change completely whenever `n` changes, so two cells of one seed share
//! nothing but their initial weights, and the seed-to-seed noise of
//! training enters every difference between cells. Here an epoch's order
//! sorts the examples by a hash of `(seed, epoch, key)`, and an example's
//! noise in an epoch is drawn from a stream seeded by the same triple: the
//! examples two sets share come in the same relative order with the same
//! noise in every epoch, whatever else either set holds. The epoch is the
//! absolute one (counting epochs before a resume), so a resumed run goes on
//! exactly as an uninterrupted one would.

use std::borrow::Cow;

use rand::{SeedableRng, rngs::StdRng};
use rand_distr::{Distribution, StandardNormal};

use crate::error::TrainError;

/// SplitMix64's finaliser: a bijective mix of 64 bits.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The hash of `(seed, epoch, key, purpose)`.
fn hash(seed: u64, epoch: u64, key: u64, purpose: u64) -> u64 {
    mix(mix(mix(mix(seed) ^ epoch) ^ key) ^ purpose)
}

/// The `purpose` of the reparameterisation noise's streams; other users
/// of [`PairedOrder::stream`] pass their own (any other value).
const NOISE: u64 = 1;

/// Order and noise of one run: the seed of its training path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PairedOrder {
    seed: u64,
}

impl PairedOrder {
    /// The schedule of the run seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Self { seed }
    }

    /// The positions `0..keys.len()` in epoch `epoch`'s order: sorted by the
    /// hash of their key (ties, from repeated keys, by position).
    pub fn epoch_order(&self, epoch: u64, keys: &[u64]) -> Vec<usize> {
        let mut tagged: Vec<(u64, usize)> = keys
            .iter()
            .enumerate()
            .map(|(i, &k)| (hash(self.seed, epoch, k, 0), i))
            .collect();
        tagged.sort_unstable();
        tagged.into_iter().map(|(_, i)| i).collect()
    }

    /// Fill `out` with the standard normal noise of the example with `key`
    /// in epoch `epoch`.
    pub fn noise(&self, epoch: u64, key: u64, out: &mut [f32]) {
        let mut rng = self.stream(epoch, key, NOISE);
        for v in out {
            *v = StandardNormal.sample(&mut rng);
        }
    }
}

impl PairedOrder {
    /// A random stream of its own for the example with `key` in `epoch`
    /// and for `purpose` (any number but 1, the noise's; e.g. whether and
    /// how a training image is distracted): the same for that example in
    /// every training set of the run.
    pub fn stream(&self, epoch: u64, key: u64, purpose: u64) -> StdRng {
        StdRng::seed_from_u64(hash(self.seed, epoch, key, purpose))
    }
}

/// The keys `0..n`: each example its own position, for a training set that
/// is not compared with another.
pub fn position_keys(n: usize) -> Vec<u64> {
    (0..n as u64).collect()
}

/// The keys of `n` examples: `keys` when given (one per example, else an
/// error), their positions otherwise.
pub fn keys_or_positions(keys: Option<&[u64]>, n: usize) -> Result<Cow<'_, [u64]>, TrainError> {
    match keys {
        Some(k) if k.len() != n => Err(TrainError::InputShape(format!(
            "{} keys for {n} examples",
            k.len()
        ))),
        Some(k) => Ok(Cow::Borrowed(k)),
        None => Ok(Cow::Owned(position_keys(n))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shared_examples_keep_their_relative_order_and_noise() {
        let s = PairedOrder::new(7);
        let all: Vec<u64> = (0..200).collect();
        // A subset: every third example dropped.
        let sub: Vec<u64> = all.iter().copied().filter(|k| k % 3 != 0).collect();
        for epoch in [0, 5] {
            let full: Vec<u64> = s.epoch_order(epoch, &all).iter().map(|&i| all[i]).collect();
            let part: Vec<u64> = s.epoch_order(epoch, &sub).iter().map(|&i| sub[i]).collect();
            let kept: Vec<u64> = full.into_iter().filter(|k| k % 3 != 0).collect();
            assert_eq!(kept, part);
        }
        let (mut a, mut b) = ([0.0f32; 8], [0.0f32; 8]);
        s.noise(3, 42, &mut a);
        s.noise(3, 42, &mut b);
        assert_eq!(a, b);
        s.noise(4, 42, &mut b);
        assert_ne!(a, b);
    }

    #[test]
    fn orders_are_permutations_that_change_with_epoch_and_seed() {
        let keys = position_keys(100);
        let a = PairedOrder::new(1).epoch_order(0, &keys);
        let mut sorted = a.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..100).collect::<Vec<_>>());
        assert_ne!(a, PairedOrder::new(1).epoch_order(1, &keys));
        assert_ne!(a, PairedOrder::new(2).epoch_order(0, &keys));
        assert_ne!(a, sorted, "not the identity");
    }

    #[test]
    fn noise_is_standard_normal() {
        let s = PairedOrder::new(0);
        let mut v = vec![0.0f32; 20_000];
        s.noise(0, 0, &mut v);
        let m = v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|&x| (f64::from(x) - m).powi(2)).sum::<f64>() / v.len() as f64;
        assert!(m.abs() < 0.03 && (var - 1.0).abs() < 0.05, "{m} {var}");
    }
}
