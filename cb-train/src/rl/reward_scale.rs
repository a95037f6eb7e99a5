//! Intrinsic-reward scaling for a runtime number of environments: cb-core's
//! [`cb_core::normalise::RewardNormaliser`] rule (divide by the running
//! standard deviation of the discounted intrinsic return, no mean removed),
//! applied to a whole time-major rollout at once.

use cb_core::normalise::RunningMeanStd;

/// Forward filter `R_t = r_t + gamma R_{t-1}` per environment, never reset
/// (the intrinsic stream is non-episodic), feeding running statistics.
#[derive(Debug, Clone)]
pub struct IntrinsicScaler {
    gamma: f32,
    returns: Vec<f32>,
    stats: RunningMeanStd,
}

impl IntrinsicScaler {
    /// A scaler for `envs` environments with discount `gamma`.
    pub fn new(envs: usize, gamma: f32) -> Self {
        Self {
            gamma,
            returns: vec![0.0; envs],
            stats: RunningMeanStd::new(),
        }
    }

    /// Feed a rollout's raw rewards (time-major, `t * envs + e`), then divide
    /// them in place by the updated return standard deviation, which is
    /// returned (1 while it is still zero).
    pub fn scale(&mut self, rewards: &mut [f32]) -> f64 {
        for step in rewards.chunks(self.returns.len()) {
            for (ret, &r) in self.returns.iter_mut().zip(step) {
                *ret = *ret * self.gamma + r;
            }
            self.stats.update(&self.returns[..step.len()]);
        }
        let std = self.stats.std();
        let std = if std > 0.0 && std.is_finite() {
            std
        } else {
            1.0
        };
        for r in rewards.iter_mut() {
            *r = (f64::from(*r) / std) as f32;
        }
        std
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaling_matches_cb_core_normaliser_for_one_environment() {
        let raw: Vec<f32> = (0..200).map(|i| ((i * 37) % 11) as f32 * 0.3).collect();
        let mut ours = IntrinsicScaler::new(1, 0.99);
        let mut scaled = raw.clone();
        ours.scale(&mut scaled);
        let mut core = cb_core::normalise::RewardNormaliser::<1>::new(0.99).unwrap();
        for &r in &raw {
            core.observe(&[r]).unwrap();
        }
        for (s, &r) in scaled.iter().zip(&raw) {
            let want = core.normalise(r);
            assert!(
                (s - want).abs() <= 1e-5 * want.abs().max(1.0),
                "{s} vs {want}"
            );
        }
    }

    #[test]
    fn a_scaled_constant_stream_has_a_stable_size() {
        let mut s = IntrinsicScaler::new(4, 0.99);
        let mut r = vec![1.0; 4 * 128];
        let std = s.scale(&mut r);
        assert!(std > 1.0 && std.is_finite());
        assert!(r.iter().all(|&v| (v - (1.0 / std) as f32).abs() < 1e-6));
    }
}
