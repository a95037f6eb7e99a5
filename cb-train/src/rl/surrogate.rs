//! PPO's minibatch objective: the clipped surrogate, the two value heads'
//! squared error and the entropy bonus.

use burn::prelude::*;
use burn::tensor::activation;

use crate::error::TrainError;
use crate::model::CbNet;
use crate::rl::config::PpoConfig;
use crate::rl::policy::{forward, values};

/// One minibatch of a rollout.
#[derive(Debug, Clone, PartialEq)]
pub struct Minibatch {
    /// Frames `[b, side * side]`, row-major.
    pub frames: Vec<f32>,
    /// Frame side in pixels.
    pub side: usize,
    /// Actions taken.
    pub actions: Vec<usize>,
    /// Their log-probabilities under the rollout policy.
    pub logp_old: Vec<f32>,
    /// Combined advantages (already normalised if wanted).
    pub advantages: Vec<f32>,
    /// Extrinsic lambda-returns (value targets).
    pub ret_ext: Vec<f32>,
    /// Intrinsic lambda-returns.
    pub ret_int: Vec<f32>,
}

/// The parts of the objective, scalar tensors on the training device.
pub struct Losses {
    /// `policy + value_coef * value - entropy_coef * entropy`: minimised.
    pub total: Tensor<1>,
    /// `-mean(min(r A, clip(r) A))`.
    pub policy: Tensor<1>,
    /// `0.5 * mean((V_ext - R_ext)^2 + (V_int - R_int)^2)`.
    pub value: Tensor<1>,
    /// Mean policy entropy, nats.
    pub entropy: Tensor<1>,
    /// The probability ratios `r`, for diagnostics.
    pub ratios: Vec<f32>,
}

/// Scale `v` to zero mean and unit standard deviation (left alone when it
/// has fewer than two values).
pub fn normalise(v: &mut [f32]) {
    if v.len() < 2 {
        return;
    }
    let n = v.len() as f32;
    let m = v.iter().sum::<f32>() / n;
    let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f32>() / n).sqrt();
    for x in v.iter_mut() {
        *x = (*x - m) / (sd + 1e-8);
    }
}

/// Evaluate the objective of `mb` for `net` on `device`; the values come
/// from `net`'s value head, or from `critic` where there is one, as
/// `p.critic` says.
pub fn losses(
    net: &CbNet,
    critic: Option<&CbNet>,
    mb: &Minibatch,
    p: &PpoConfig,
    device: &Device,
) -> Result<Losses, TrainError> {
    let b = mb.actions.len();
    let vec1 = |v: &[f32]| Tensor::<1>::from_data(TensorData::new(v.to_vec(), [b]), device);
    let x = Tensor::<4>::from_data(
        TensorData::new(mb.frames.clone(), [b, 1, mb.side, mb.side]),
        device,
    );
    let acts: Vec<i64> = mb.actions.iter().map(|&a| a as i64).collect();
    let acts = Tensor::<2, Int>::from_data(TensorData::new(acts, [b, 1]), device);
    let a = vec1(&mb.advantages);
    let o = forward(net, x.clone())?;
    // Where there is a critic the intrinsic value is its own, and the
    // extrinsic one too when `p.critic` says so; the policy's value head
    // is then left out of the loss.
    let critic_values = critic.map(|c| values(c, x)).transpose()?;
    let ext_values = match &critic_values {
        Some(v) if p.critic.extrinsic_on_critic() => v.clone(),
        _ => o.values.clone(),
    };
    let int_values = critic_values.unwrap_or(o.values);
    let logits = o.logits;
    let logp_all = activation::log_softmax(logits, 1);
    let logp = logp_all.clone().gather(1, acts).reshape([b]);
    let ratio = (logp - vec1(&mb.logp_old)).exp();
    let ratios = crate::export::values(ratio.clone())?;
    let policy = (ratio.clone() * a.clone())
        .min_pair(ratio.clamp(1.0 - p.clip, 1.0 + p.clip) * a)
        .mean()
        .neg();
    let ve = ext_values.narrow(1, 0, 1).reshape([b]);
    let vi = int_values.narrow(1, 1, 1).reshape([b]);
    let value = ((ve - vec1(&mb.ret_ext)).powi_scalar(2) + (vi - vec1(&mb.ret_int)).powi_scalar(2))
        .mean()
        .mul_scalar(0.5);
    let entropy = (logp_all.clone().exp() * logp_all).sum_dim(1).mean().neg();
    let total = policy.clone() + value.clone().mul_scalar(p.value_coef)
        - entropy.clone().mul_scalar(p.entropy);
    Ok(Losses {
        total,
        policy,
        value,
        entropy,
        ratios,
    })
}
