//! The PPO policy: the shared trunk with a 5-way policy head and a value
//! head of two outputs (extrinsic, intrinsic), and action sampling.

use burn::prelude::*;
use cb_core::blob::Heads;
use firmware_sim::treasure_hunt::Action;
use rand::Rng;

use crate::error::TrainError;
use crate::model::CbNet;
use crate::rl::config::RlConfig;

/// Policy and values of a batch.
pub struct Outputs {
    /// Logits `[batch, actions]`.
    pub logits: Tensor<2>,
    /// Values `[batch, 2]`: extrinsic, intrinsic.
    pub values: Tensor<2>,
}

/// A fresh policy network for `cfg` on `device`, seeded by `seed`.
pub fn policy_net(cfg: &RlConfig, device: &Device, seed: u64) -> Result<CbNet, TrainError> {
    let arch = cfg.net.architecture(
        cfg.world.image_side(),
        Heads {
            latent: None,
            policy_actions: Some(Action::COUNT as u16),
            value_outputs: Some(2),
        },
    )?;
    CbNet::new_seeded(&arch, None, device, seed)
}

/// Logits and values of frames `x` `[batch, 1, side, side]` (pixels in [0, 1]).
pub fn forward(net: &CbNet, x: Tensor<4>) -> Result<Outputs, TrainError> {
    let f = net.features(x);
    let (Some(p), Some(v)) = (&net.policy, &net.value) else {
        return Err(TrainError::Internal("policy network without its heads"));
    };
    Ok(Outputs {
        logits: p.forward(f.clone()),
        values: v.forward(f),
    })
}

/// Sample an action from one row of logits; returns the action and its log
/// probability under the softmax (the onboard loop's sampler, shared).
pub fn sample(logits: &[f32], rng: &mut impl Rng) -> (usize, f32) {
    firmware_sim::onboard::sample_action(logits, rng)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn sampling_follows_the_softmax() {
        let logits = [0.0f32, (3.0f32).ln(), f32::NEG_INFINITY, 0.0, 0.0];
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let mut counts = [0usize; 5];
        let n = 60_000;
        for _ in 0..n {
            let (a, logp) = sample(&logits, &mut rng);
            counts[a] += 1;
            let want = if a == 1 {
                (3.0f32 / 6.0).ln()
            } else {
                (1.0f32 / 6.0).ln()
            };
            assert!((logp - want).abs() < 1e-5);
        }
        assert_eq!(counts[2], 0);
        let share = counts[1] as f64 / n as f64;
        assert!((share - 0.5).abs() < 0.01, "{share}");
    }
}
