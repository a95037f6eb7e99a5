//! One PPO update's optimisation: epochs of shuffled minibatches, each a
//! policy step on the clipped surrogate and a step of the exploration model
//! on (part of) the same minibatch.

use std::time::Instant;

use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;

use crate::error::TrainError;
use crate::model::CbNet;
use crate::rl::config::PpoConfig;
use crate::rl::exploration::{Batch, Exploration};
use crate::rl::surrogate::{self, Minibatch, normalise};
use crate::train::scalar;

/// Per-transition targets of the update (index as in the rollout).
pub struct Targets<'a> {
    /// Combined advantages `ext_coef * A_ext + int_coef * A_int`.
    pub advantages: &'a [f32],
    /// Log-probabilities of the actions under the rollout policy.
    pub logp_old: &'a [f32],
    /// Extrinsic lambda-returns.
    pub ret_ext: &'a [f32],
    /// Intrinsic lambda-returns.
    pub ret_int: &'a [f32],
}

/// The update's losses and diagnostics, averaged over its minibatches.
pub struct UpdateLosses {
    /// Mean clipped-surrogate loss.
    pub policy: f32,
    /// Mean value loss (both heads).
    pub value: f32,
    /// Mean policy entropy.
    pub entropy: f32,
    /// Mean exploration-model loss.
    pub bonus: f32,
    /// Mean `(r - 1) - ln r` over all minibatch samples.
    pub approx_kl: f64,
    /// Share of minibatch samples whose ratio was outside the clip range.
    pub clip_fraction: f64,
    /// Seconds spent training the exploration model.
    pub bonus_seconds: f64,
}

/// What one update optimises, beside the networks.
pub struct Update<'a, 'b> {
    /// The rollout as the exploration model sees it.
    pub batch: &'a Batch<'b>,
    /// The targets.
    pub targets: Targets<'a>,
    /// PPO's settings.
    pub ppo: &'a PpoConfig,
    /// Share of each minibatch the exploration model trains on.
    pub bonus_proportion: f32,
}

/// Run `u.ppo.epochs` epochs over the rollout: `net` steps with `optim`,
/// the exploration model with its own optimiser; minibatch order from `rng`.
/// Returns the updated policy and the losses.
pub fn optimise(
    mut net: CbNet,
    optim: &mut ModuleOptimizer,
    explorer: &mut dyn Exploration,
    u: &Update<'_, '_>,
    rng: &mut StdRng,
    device: &Device,
) -> Result<(CbNet, UpdateLosses), TrainError> {
    let (p, b, t) = (u.ppo, u.batch, &u.targets);
    let batch = b.actions.len();
    let mut order: Vec<usize> = (0..batch).collect();
    let mb = batch.div_ceil(p.minibatches);
    let bonus_take = ((mb as f32 * u.bonus_proportion).ceil() as usize).max(1);
    let (mut pl, mut vl, mut ent, mut bl, mut count) = (0.0, 0.0, 0.0, 0.0, 0.0f32);
    let (mut kl_sum, mut clipped, mut samples) = (0.0f64, 0usize, 0usize);
    let mut bonus_seconds = 0.0;
    for _ in 0..p.epochs {
        order.shuffle(rng);
        for idx in order.chunks(mb) {
            let pick = |v: &[f32]| idx.iter().map(|&i| v[i]).collect::<Vec<f32>>();
            let mut a = pick(t.advantages);
            if p.normalise_advantage {
                normalise(&mut a);
            }
            let mb_data = Minibatch {
                frames: b.frames(b.obs, idx),
                side: b.side,
                actions: idx.iter().map(|&i| b.actions[i]).collect(),
                logp_old: pick(t.logp_old),
                advantages: a,
                ret_ext: pick(t.ret_ext),
                ret_int: pick(t.ret_int),
            };
            let l = surrogate::losses(&net, &mb_data, p, device)?;
            for r in &l.ratios {
                kl_sum += f64::from(r - 1.0 - r.ln());
                clipped += usize::from((r - 1.0).abs() > p.clip);
                samples += 1;
            }
            pl += scalar(l.policy.clone());
            vl += scalar(l.value.clone());
            ent += scalar(l.entropy.clone());
            let grads = GradientsParams::from_grads(l.total.backward(), &net);
            net = optim.step(p.lr, net, grads);
            let tb = Instant::now();
            bl += explorer.train_step(b, &idx[..bonus_take.min(idx.len())])?;
            bonus_seconds += tb.elapsed().as_secs_f64();
            count += 1.0;
        }
    }
    let losses = UpdateLosses {
        policy: pl / count,
        value: vl / count,
        entropy: ent / count,
        bonus: bl / count,
        approx_kl: kl_sum / samples.max(1) as f64,
        clip_fraction: clipped as f64 / samples.max(1) as f64,
        bonus_seconds,
    };
    Ok((net, losses))
}
