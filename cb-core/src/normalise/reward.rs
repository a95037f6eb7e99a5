//! The intrinsic-reward normaliser of RND and CB.

use super::RunningMeanStd;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Scales intrinsic rewards by the running standard deviation of the
/// discounted intrinsic return, as RND and CB do: per environment a forward
/// filter `R_t = r_t + gamma * R_{t-1}` (never reset at episode ends: the
/// intrinsic stream is non-episodic), whose values feed a [`RunningMeanStd`];
/// a reward is then `r / sqrt(var)`, with no mean subtracted.
///
/// `N` is the number of environments stepped together (1 onboard). The state
/// is plain data: persist it with serde (e.g. `postcard`) across reboots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RewardState<N>")]
pub struct RewardNormaliser<const N: usize> {
    gamma: f32,
    returns: heapless::Vec<f32, N>,
    stats: RunningMeanStd,
}

/// The serialised form, checked on the way in: a persisted state with the wrong
/// number of environments or a bad gamma is refused, not half-used.
#[derive(Deserialize)]
struct RewardState<const N: usize> {
    gamma: f32,
    returns: heapless::Vec<f32, N>,
    stats: RunningMeanStd,
}

impl<const N: usize> TryFrom<RewardState<N>> for RewardNormaliser<N> {
    type Error = Error;

    fn try_from(s: RewardState<N>) -> Result<Self> {
        let mut n = Self::new(s.gamma)?;
        if s.returns.len() != N {
            return Err(Error::LengthMismatch {
                expected: N,
                found: s.returns.len(),
            });
        }
        if s.returns.iter().any(|r| !r.is_finite())
            || !(s.stats.var().is_finite() && s.stats.var() >= 0.0 && s.stats.count() > 0.0)
        {
            return Err(Error::InvalidParameter {
                name: "persisted reward statistics",
            });
        }
        n.returns = s.returns;
        n.stats = s.stats;
        Ok(n)
    }
}

impl<const N: usize> RewardNormaliser<N> {
    /// A normaliser with discount `gamma` (0.99 in the paper), in `[0, 1)`.
    pub fn new(gamma: f32) -> Result<Self> {
        if !(0.0..1.0).contains(&gamma) {
            return Err(Error::InvalidParameter { name: "gamma" });
        }
        let mut returns = heapless::Vec::new();
        for _ in 0..N {
            // Cannot fail: the vector has capacity N.
            let _ = returns.push(0.0);
        }
        Ok(Self {
            gamma,
            returns,
            stats: RunningMeanStd::new(),
        })
    }

    /// Feed one step of raw intrinsic rewards, one per environment, and update
    /// the return statistics. Errors on a wrong length or a non-finite reward,
    /// leaving the state untouched.
    pub fn observe(&mut self, rewards: &[f32]) -> Result<()> {
        if rewards.len() != N {
            return Err(Error::LengthMismatch {
                expected: N,
                found: rewards.len(),
            });
        }
        if let Some(element) = rewards.iter().position(|r| !r.is_finite()) {
            return Err(Error::NonFiniteInput { element });
        }
        for (ret, &r) in self.returns.iter_mut().zip(rewards) {
            *ret = *ret * self.gamma + r;
        }
        self.stats.update(&self.returns);
        Ok(())
    }

    /// `reward / sqrt(var)` of the discounted return seen so far.
    pub fn normalise(&self, reward: f32) -> f32 {
        let std = self.stats.std();
        if std > 0.0 {
            (f64::from(reward) / std) as f32
        } else {
            reward
        }
    }

    /// Statistics of the discounted intrinsic return.
    pub fn stats(&self) -> &RunningMeanStd {
        &self.stats
    }

    /// The discount.
    pub fn gamma(&self) -> f32 {
        self.gamma
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_reward_is_scaled_by_the_return_std() {
        let mut n = RewardNormaliser::<1>::new(0.5).unwrap();
        // Returns: 1, 1.5, 1.75, 1.875 -> their population std (plus the tiny prior).
        for _ in 0..4 {
            n.observe(&[1.0]).unwrap();
        }
        let rets = [1.0f64, 1.5, 1.75, 1.875];
        let mean = rets.iter().sum::<f64>() / 4.0;
        let var = rets.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / 4.0;
        let want = 1.0 / var.sqrt();
        let got = f64::from(n.normalise(1.0));
        assert!((got - want).abs() < 1e-3 * want, "{got} vs {want}");
    }

    #[test]
    fn wrong_length_and_nan_are_rejected_without_change() {
        let mut n = RewardNormaliser::<2>::new(0.99).unwrap();
        n.observe(&[0.1, 0.2]).unwrap();
        let before = n.clone();
        assert_eq!(
            n.observe(&[0.1]),
            Err(Error::LengthMismatch {
                expected: 2,
                found: 1
            })
        );
        assert_eq!(
            n.observe(&[0.1, f32::NAN]),
            Err(Error::NonFiniteInput { element: 1 })
        );
        assert_eq!(n, before);
    }

    #[test]
    fn bad_gamma_is_rejected() {
        assert!(RewardNormaliser::<1>::new(1.0).is_err());
        assert!(RewardNormaliser::<1>::new(-0.1).is_err());
        assert!(RewardNormaliser::<1>::new(f32::NAN).is_err());
    }

    #[test]
    fn state_round_trips_through_postcard() {
        let mut n = RewardNormaliser::<3>::new(0.99).unwrap();
        n.observe(&[0.5, 1.0, 2.0]).unwrap();
        n.observe(&[0.1, 0.0, 3.0]).unwrap();
        let mut buf = [0u8; 128];
        let used = postcard::to_slice(&n, &mut buf).unwrap();
        let back: RewardNormaliser<3> = postcard::from_bytes(used).unwrap();
        assert_eq!(back, n);
    }

    #[test]
    fn persisted_state_for_another_env_count_is_refused() {
        let n = RewardNormaliser::<2>::new(0.99).unwrap();
        let mut buf = [0u8; 128];
        let used = postcard::to_slice(&n, &mut buf).unwrap();
        assert!(postcard::from_bytes::<RewardNormaliser<3>>(used).is_err());
    }
}
