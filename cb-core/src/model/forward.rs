//! The f32 forward pass: normalise, run the trunk, run the heads, compute the
//! bonus.

use super::plan::{DenseHead, Plan, Step};
use crate::arch_walk::conv_out_len;
use crate::bonus;
use crate::error::{Error, Result};
use crate::kernels::{activation, conv2d, dense};
use crate::normalise::ObservationNormaliser;
use crate::observation::Observation;
use crate::scratch::{Layout, first, first_mut};

/// Where in the network a traced tensor comes from (see
/// [`crate::Model::infer_traced`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    /// The normalised, clipped input.
    Input,
    /// The output of architecture layer `i`.
    Layer(usize),
    /// The posterior mean.
    Mu,
    /// The sigma head before softplus.
    SigmaPre,
    /// The policy logits.
    Policy,
    /// The value outputs.
    Value,
}

/// The compressor's posterior `p(Z|x) = N(mu, diag sigma^2)` and its bonus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Posterior<'s> {
    /// Posterior mean, length `K`.
    pub mu: &'s [f32],
    /// Posterior standard deviation `softplus(pre-activation)`, length `K`. May
    /// underflow to 0 for very negative pre-activations; the bonus stays exact.
    pub sigma: &'s [f32],
    /// `KL[p(Z|x) || N(0, I)]` in nats, Eq. (7): the novelty bonus.
    pub bonus: f32,
}

impl Posterior<'_> {
    /// `sum_k sigma_k`: the bonus of CB-noKL (the same network trained with
    /// `beta = 0`, whose KL carries no novelty), per the paper's Section 5.
    pub fn sigma_sum(&self) -> f32 {
        self.sigma.iter().sum()
    }

    /// The mean part of the bonus, `0.5 * sum_k mu_k^2`: the nats the code's
    /// offset from the prior's mean costs.
    pub fn kl_mean_part(&self) -> f32 {
        0.5 * self.mu.iter().map(|m| m * m).sum::<f32>()
    }

    /// The variance part of the bonus, `0.5 * sum_k (sigma_k^2 - 1 - ln
    /// sigma_k^2)` (= `bonus - kl_mean_part()`): the nats the code's
    /// precision costs. CB-sigma's bonus; it leaves out the mean part, which
    /// carries the code's free scale (see the trainer's `Method::CbSigma`).
    pub fn kl_variance_part(&self) -> f32 {
        self.bonus - self.kl_mean_part()
    }
}

/// Everything one forward pass computes; each head that the model lacks is `None`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outputs<'s> {
    /// The compressor head's posterior and bonus.
    pub posterior: Option<Posterior<'s>>,
    /// Policy logits, one per action (no softmax applied).
    pub policy_logits: Option<&'s [f32]>,
    /// Value-head outputs.
    pub values: Option<&'s [f32]>,
}

fn run_head<'s>(
    head: Option<DenseHead<'_>>,
    features: &[f32],
    buf: &'s mut [f32],
) -> Result<Option<&'s [f32]>> {
    match head {
        Some(h) => {
            dense::forward(features, h.weight, h.bias, buf)?;
            Ok(Some(buf))
        }
        None => Ok(None),
    }
}

/// The scratch layout of `plan`'s forward pass, in f32.
pub(super) fn layout(plan: &Plan<'_>) -> Result<Layout> {
    let latent = plan.compressor.map_or(0, |(mu, _)| mu.outputs);
    let actions = plan.policy.map_or(0, |h| h.outputs);
    let values = plan.value.map_or(0, |h| h.outputs);
    let s = &plan.sizes;
    Layout::new(s.max_activation, s.max_packed, latent, actions, values).ok_or(Error::SizeOverflow)
}

/// Normalise `obs` into `cur` and run the trunk of `plan` (the two
/// activation buffers swap after each layer, `col` holds the convolutions'
/// packed patches), handing every intermediate tensor to `trace`; returns the
/// features.
fn trunk<'r, O: Observation + ?Sized>(
    plan: &Plan<'_>,
    normaliser: &ObservationNormaliser<'_>,
    obs: &O,
    mut cur: &'r mut [f32],
    mut next: &'r mut [f32],
    col: &mut [f32],
    trace: &mut dyn FnMut(Stage, &[f32]),
) -> Result<&'r [f32]> {
    obs.normalise_into(normaliser, cur)?;
    let mut len = plan.sizes.input_len;
    trace(Stage::Input, first(cur, len)?);
    for (index, step) in plan.steps.iter().enumerate() {
        match *step {
            Step::Conv {
                ref shape,
                weight,
                bias,
            } => {
                let out_len = conv_out_len(shape)?;
                let out = first_mut(next, out_len)?;
                conv2d::forward(shape, first(cur, len)?, weight, bias, col, out)?;
                core::mem::swap(&mut cur, &mut next);
                len = out_len;
            }
            Step::Dense {
                inputs,
                outputs,
                weight,
                bias,
            } => {
                let out = first_mut(next, outputs)?;
                dense::forward(first(cur, inputs)?, weight, bias, out)?;
                core::mem::swap(&mut cur, &mut next);
                len = outputs;
            }
            Step::Activation { act, len: n } => activation::apply(act, first_mut(cur, n)?),
            Step::Flatten => {}
        }
        trace(Stage::Layer(index), first(cur, len)?);
    }
    first(cur, plan.sizes.features)
}

/// f32 scratch of [`bonuses`] for `n` observations: one pass's, then `n`
/// feature vectors and `n` outputs of each compressor head.
pub(super) fn batch_scratch_len(plan: &Plan<'_>, n: usize) -> Option<usize> {
    let latent = plan.compressor.map_or(0, |(mu, _)| mu.outputs);
    let per = latent.checked_mul(2)?.checked_add(plan.sizes.features)?;
    layout(plan).ok()?.total().checked_add(per.checked_mul(n)?)
}

/// The bonus of each of the `out.len()` observations concatenated in
/// `observations`; see [`crate::Model::bonuses`].
pub(super) fn bonuses<T>(
    plan: &Plan<'_>,
    normaliser: &ObservationNormaliser<'_>,
    observations: &[T],
    scratch: &mut [f32],
    out: &mut [f32],
) -> Result<()>
where
    [T]: Observation,
{
    let (mu_head, sigma_head) = plan.compressor.ok_or(Error::NoCompressorHead)?;
    let (n, input_len) = (out.len(), plan.sizes.input_len);
    let expected = n.checked_mul(input_len).ok_or(Error::SizeOverflow)?;
    if observations.len() != expected || input_len == 0 {
        return Err(Error::InputLength {
            expected,
            found: observations.len(),
        });
    }
    let needed = batch_scratch_len(plan, n).ok_or(Error::SizeOverflow)?;
    if scratch.len() < needed {
        return Err(Error::ScratchTooSmall {
            needed,
            found: scratch.len(),
        });
    }
    let layout = layout(plan)?;
    let (k, f) = (mu_head.outputs, plan.sizes.features);
    let (one, rest) = scratch.split_at_mut(layout.total());
    let (features, rest) = rest.split_at_mut(n * f);
    let (mus, rest) = rest.split_at_mut(n * k);
    let sigmas = first_mut(rest, n * k)?;
    for (obs, dst) in observations
        .chunks_exact(input_len)
        .zip(features.chunks_exact_mut(f.max(1)))
    {
        let r = layout.split(&mut *one)?;
        let feat = trunk(plan, normaliser, obs, r.cur, r.next, r.col, &mut |_, _| {})?;
        for (d, &v) in dst.iter_mut().zip(feat) {
            *d = v;
        }
    }
    dense::forward_batch(features, n, mu_head.weight, mu_head.bias, mus)?;
    dense::forward_batch(features, n, sigma_head.weight, sigma_head.bias, sigmas)?;
    for ((mu, pre), o) in mus
        .chunks_exact(k.max(1))
        .zip(sigmas.chunks_exact(k.max(1)))
        .zip(out.iter_mut())
    {
        // The terms of [`infer_traced`]'s sum, in the same order.
        let bonus = bonus::kl_bonus(mu, pre);
        if !bonus.is_finite() {
            return Err(Error::NonFiniteOutput);
        }
        *o = bonus;
    }
    Ok(())
}

/// Run `plan` on `obs` (normalised by `normaliser`) in `scratch`, handing
/// every intermediate tensor to `trace`; see [`crate::Model::infer_traced`].
pub(super) fn infer_traced<'s, O: Observation + ?Sized>(
    plan: &Plan<'_>,
    normaliser: &ObservationNormaliser<'_>,
    obs: &O,
    scratch: &'s mut [f32],
    trace: &mut dyn FnMut(Stage, &[f32]),
) -> Result<Outputs<'s>> {
    let layout = layout(plan)?;
    layout.check(scratch)?;
    let r = layout.split(scratch)?;
    let features = trunk(plan, normaliser, obs, r.cur, r.next, r.col, trace)?;

    let posterior = match plan.compressor {
        Some((mu_head, sigma_head)) => {
            let (mu_buf, sigma_buf) = (r.mu, r.sigma);
            dense::forward(features, mu_head.weight, mu_head.bias, mu_buf)?;
            dense::forward(features, sigma_head.weight, sigma_head.bias, sigma_buf)?;
            trace(Stage::Mu, mu_buf);
            trace(Stage::SigmaPre, sigma_buf);
            let mut bonus = 0.0f32;
            for (&m, s) in mu_buf.iter().zip(sigma_buf.iter_mut()) {
                bonus += bonus::kl_term(m, *s);
                *s = bonus::softplus(*s);
            }
            if !bonus.is_finite() {
                return Err(Error::NonFiniteOutput);
            }
            Some(Posterior {
                mu: mu_buf,
                sigma: sigma_buf,
                bonus,
            })
        }
        None => None,
    };
    let policy_logits = run_head(plan.policy, features, r.policy)?;
    if let Some(p) = policy_logits {
        trace(Stage::Policy, p);
    }
    let values = run_head(plan.value, features, r.value)?;
    if let Some(v) = values {
        trace(Stage::Value, v);
    }
    let finite = |o: Option<&[f32]>| o.is_none_or(|v| v.iter().all(|x| x.is_finite()));
    if !finite(policy_logits) || !finite(values) {
        return Err(Error::NonFiniteOutput);
    }
    Ok(Outputs {
        posterior,
        policy_logits,
        values,
    })
}
