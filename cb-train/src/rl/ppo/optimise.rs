//! One PPO update's optimisation: epochs of shuffled minibatches, each a
//! policy step on the clipped surrogate and a step of the exploration model
//! on (part of) the same minibatch. The two never read each other's
//! weights, so the exploration model trains on a thread of its own while the
//! policy trains (`ppo.bonus_thread`), with the same result.

use std::time::Instant;

use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;

use crate::error::TrainError;
use crate::model::CbNet;
use crate::rl::config::PpoConfig;
use crate::rl::exploration::{Batch, Exploration};
use crate::rl::policy::Critic;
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
    /// Wall-clock seconds the exploration model's training added to the
    /// update: its whole training time when it trains after the policy, the
    /// time left after the policy's steps when it trains on its own thread.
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

/// Run `u.ppo.epochs` epochs over the rollout: `net` steps with `optim`
/// (and `critic`, where there is one, with its own in the same steps), the
/// exploration model with its own optimiser; minibatch order from `rng`.
/// Returns the updated policy and the losses.
pub fn optimise(
    net: CbNet,
    optim: &mut ModuleOptimizer,
    critic: &mut Option<Critic>,
    explorer: &mut dyn Exploration,
    u: &Update<'_, '_>,
    rng: &mut StdRng,
    device: &Device,
) -> Result<(CbNet, UpdateLosses), TrainError> {
    let (p, b) = (u.ppo, u.batch);
    let batch = b.actions.len();
    let mb = batch.div_ceil(p.minibatches).max(1);
    // Every epoch's order is drawn up front, so that the policy and the
    // exploration model can walk the same minibatches independently.
    let mut order: Vec<usize> = (0..batch).collect();
    let orders: Vec<Vec<usize>> = (0..p.epochs)
        .map(|_| {
            order.shuffle(rng);
            order.clone()
        })
        .collect();
    let minibatches: Vec<&[usize]> = orders.iter().flat_map(|o| o.chunks(mb)).collect();
    let bonus_take = ((mb as f32 * u.bonus_proportion).ceil() as usize).max(1);
    let bonus_idx: Vec<&[usize]> = minibatches
        .iter()
        .map(|idx| &idx[..bonus_take.min(idx.len())])
        .collect();
    let train_bonus = |explorer: &mut dyn Exploration| -> Result<(f32, f64), TrainError> {
        let tb = Instant::now();
        let mut loss = 0.0;
        for idx in &bonus_idx {
            loss += explorer.train_step(b, idx)?;
        }
        Ok((loss, tb.elapsed().as_secs_f64()))
    };
    let ((net, policy), (bonus_loss, bonus_seconds)) = if p.bonus_thread && explorer.trains() {
        std::thread::scope(|s| {
            let worker = s.spawn(|| train_bonus(explorer));
            let policy = train_policy(net, optim, critic, u, &minibatches, device);
            // Time the policy's thread waits for the exploration model: what
            // the model costs the update's wall time.
            let waited = Instant::now();
            // A panic on the model's thread is a bug: carry it on, message
            // and all, as the scope would.
            let bonus = worker
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            let waited = waited.elapsed().as_secs_f64();
            // The policy's error first: it is the one the run was waiting on.
            let policy = policy?;
            Ok::<_, TrainError>((policy, (bonus?.0, waited)))
        })?
    } else {
        let policy = train_policy(net, optim, critic, u, &minibatches, device)?;
        (policy, train_bonus(explorer)?)
    };
    let count = minibatches.len().max(1) as f32;
    let losses = UpdateLosses {
        policy: policy.policy / count,
        value: policy.value / count,
        entropy: policy.entropy / count,
        bonus: bonus_loss / count,
        approx_kl: policy.kl_sum / policy.samples.max(1) as f64,
        clip_fraction: policy.clipped as f64 / policy.samples.max(1) as f64,
        bonus_seconds,
    };
    Ok((net, losses))
}

/// Sums over the policy's minibatch steps.
#[derive(Default)]
struct PolicySums {
    policy: f32,
    value: f32,
    entropy: f32,
    kl_sum: f64,
    clipped: usize,
    samples: usize,
}

/// The policy's clipped-surrogate steps on `minibatches`, in order; the
/// critic, where there is one, steps on the value loss in the same steps.
fn train_policy(
    mut net: CbNet,
    optim: &mut ModuleOptimizer,
    critic: &mut Option<Critic>,
    u: &Update<'_, '_>,
    minibatches: &[&[usize]],
    device: &Device,
) -> Result<(CbNet, PolicySums), TrainError> {
    let (p, b, t) = (u.ppo, u.batch, &u.targets);
    let mut sums = PolicySums::default();
    for idx in minibatches {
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
        let l = surrogate::losses(&net, critic.as_ref().map(|c| &c.net), &mb_data, p, device)?;
        for r in &l.ratios {
            sums.kl_sum += f64::from(r - 1.0 - r.ln());
            sums.clipped += usize::from((r - 1.0).abs() > p.clip);
            sums.samples += 1;
        }
        sums.policy += scalar(l.policy.clone());
        sums.value += scalar(l.value.clone());
        sums.entropy += scalar(l.entropy.clone());
        let mut grads = l.total.backward();
        if let Some(Critic {
            net: c,
            optim: mut c_optim,
        }) = critic.take()
        {
            let c_grads = GradientsParams::from_module(&mut grads, &c);
            let c = c_optim.step(p.lr, c, c_grads);
            *critic = Some(Critic {
                net: c,
                optim: c_optim,
            });
        }
        let grads = GradientsParams::from_module(&mut grads, &net);
        net = optim.step(p.lr, net, grads);
    }
    Ok((net, sums))
}
