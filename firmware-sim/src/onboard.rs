//! The onboard loop on Treasure Hunt: a trained policy blob picks each action
//! and a trained compressor blob scores each frame's novelty, both through
//! cb-core (f32), with the intrinsic reward normalised as on a device. This is
//! the end of the trainer -> blob -> cb-core path for the RL setting.

use std::time::Instant;

use cb_core::Model;
use cb_core::normalise::RewardNormaliser;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::treasure_hunt::{Action, World, WorldConfig};

/// One step's telemetry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Telemetry {
    /// Step index.
    pub step: usize,
    /// Action taken.
    pub action: usize,
    /// Extrinsic reward.
    pub reward: f32,
    /// The scored frame carried the distraction.
    pub distracted: bool,
    /// Raw KL bonus of the frame.
    pub bonus: f32,
    /// Bonus after the running reward normaliser.
    pub normalised: f32,
    /// Microseconds for policy + compressor + normaliser.
    pub latency_us: f64,
}

/// Totals of a run of the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Steps run.
    pub steps: usize,
    /// Items taken.
    pub items: f32,
    /// Frames with the distraction.
    pub distracted_frames: usize,
    /// Mean raw bonus on clean frames (NaN if none).
    pub mean_bonus_clean: f64,
    /// Mean raw bonus on distracted frames (NaN if none).
    pub mean_bonus_distracted: f64,
    /// Mean latency per step, microseconds.
    pub mean_latency_us: f64,
}

/// What can go wrong in the loop.
#[derive(Debug, thiserror::Error)]
pub enum OnboardError {
    /// cb-core rejected a blob or an input.
    #[error("cb-core: {0}")]
    Core(#[from] cb_core::Error),
    /// The world could not be built.
    #[error(transparent)]
    World(#[from] crate::treasure_hunt::WorldError),
    /// A blob does not fit the world or its role.
    #[error("{0}")]
    Mismatch(String),
}

/// Run `steps` steps of the world `cfg` (seeded by `seed`): the policy blob
/// samples each action from its softmax, the compressor blob scores each new
/// frame; `sink` receives every step's telemetry.
pub fn run(
    policy: &Model<'_>,
    compressor: &Model<'_>,
    cfg: WorldConfig,
    steps: usize,
    seed: u64,
    sink: &mut dyn FnMut(&Telemetry),
) -> Result<Summary, OnboardError> {
    let len = cfg.obs_len();
    for (name, m) in [("policy", policy), ("compressor", compressor)] {
        if m.input_len() != len {
            return Err(OnboardError::Mismatch(format!(
                "the {name} blob takes {} inputs, the world's frames have {len}",
                m.input_len()
            )));
        }
    }
    if compressor.latent_len().is_none() {
        return Err(OnboardError::Mismatch(
            "the compressor blob has no latent head".into(),
        ));
    }
    let mut world = World::new(cfg, seed)?;
    let mut rng = StdRng::seed_from_u64(seed ^ 0x000B_0A4D);
    let mut policy_scratch = vec![0.0f32; policy.scratch_len()];
    let mut scratch = vec![0.0f32; compressor.scratch_len()];
    let mut normaliser = RewardNormaliser::<1>::new(0.99)?;
    let (mut items, mut sums, mut total_us) = (0.0f32, [(0.0f64, 0usize); 2], 0.0f64);
    for step in 0..steps {
        let t = Instant::now();
        let logits = policy
            .infer(world.frame(), &mut policy_scratch)?
            .policy_logits
            .ok_or_else(|| OnboardError::Mismatch("the policy blob has no policy head".into()))?;
        if logits.len() != Action::COUNT {
            return Err(OnboardError::Mismatch(format!(
                "the policy blob has {} actions, the world {}",
                logits.len(),
                Action::COUNT
            )));
        }
        let (action, _) = sample_action(logits, &mut rng);
        let info = world.step(Action::from_index(action)?);
        let bonus = compressor.posterior(world.frame(), &mut scratch)?.bonus;
        normaliser.observe(&[bonus])?;
        let normalised = normaliser.normalise(bonus);
        let us = t.elapsed().as_secs_f64() * 1e6;
        total_us += us;
        items += info.reward;
        let s = &mut sums[usize::from(info.distracted)];
        s.0 += f64::from(bonus);
        s.1 += 1;
        sink(&Telemetry {
            step,
            action,
            reward: info.reward,
            distracted: info.distracted,
            bonus,
            normalised,
            latency_us: us,
        });
    }
    let mean = |(s, n): (f64, usize)| if n > 0 { s / n as f64 } else { f64::NAN };
    Ok(Summary {
        steps,
        items,
        distracted_frames: sums[1].1,
        mean_bonus_clean: mean(sums[0]),
        mean_bonus_distracted: mean(sums[1]),
        mean_latency_us: total_us / steps.max(1) as f64,
    })
}

/// Sample an action index from softmax(`logits`); returns it and its log
/// probability. The trainer's rollouts and the onboard loop both sample with
/// this, so a policy behaves the same in both. Allocation-free: it runs once
/// per world per step.
pub fn sample_action(logits: &[f32], rng: &mut impl Rng) -> (usize, f32) {
    let max = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let weight = |l: f32| f64::from(l - max).exp();
    let total: f64 = logits.iter().map(|&l| weight(l)).sum();
    let mut u = rng.random::<f64>() * total;
    let mut chosen = (
        logits.len().saturating_sub(1),
        logits.last().map_or(0.0, |&l| weight(l)),
    );
    for (i, &l) in logits.iter().enumerate() {
        let w = weight(l);
        if u < w {
            chosen = (i, w);
            break;
        }
        u -= w;
    }
    (chosen.0, (chosen.1 / total).ln() as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampling_follows_the_softmax() {
        let logits = [0.0f32, (3.0f32).ln(), f32::NEG_INFINITY, 0.0, 0.0];
        let mut rng = StdRng::seed_from_u64(3);
        let mut counts = [0usize; 5];
        let n = 60_000;
        for _ in 0..n {
            let (a, logp) = sample_action(&logits, &mut rng);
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
