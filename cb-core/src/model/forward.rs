//! The forward pass: normalise, run the trunk, run the heads, compute the bonus.

use super::Model;
use super::plan::{DenseHead, Plan, Step};
use crate::bonus;
use crate::error::{Error, Result};
use crate::kernels::{activation, conv2d, dense};
use crate::normalise::ObservationNormaliser;

/// How the caller's scratch is cut up: `[act A][act B][packed patches][mu]
/// [sigma][policy logits][values]`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Layout {
    act: usize,
    col: usize,
    latent: usize,
    actions: usize,
    values: usize,
    pub total: usize,
}

impl Layout {
    pub fn new(plan: &Plan<'_>) -> Result<Self> {
        let latent = plan.compressor.map_or(0, |(mu, _)| mu.outputs);
        let actions = plan.policy.map_or(0, |h| h.outputs);
        let values = plan.value.map_or(0, |h| h.outputs);
        let act = plan.max_activation;
        let total = [act, act, plan.max_col, latent, latent, actions, values]
            .iter()
            .try_fold(0usize, |acc, &n| acc.checked_add(n))
            .ok_or(Error::SizeOverflow)?;
        Ok(Self {
            act,
            col: plan.max_col,
            latent,
            actions,
            values,
            total,
        })
    }
}

/// Where in the network a traced tensor comes from (see
/// [`Model::infer_traced`]).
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

/// Something a model can take as one observation.
///
/// Implemented for `[f32]` (observations on the trainer's scale, e.g. `[0, 1]`)
/// and `[u8]` (raw pixels, multiplied by the blob's pixel scale first). Sealed.
pub trait Observation: sealed::Sealed {
    /// Write the normalised network input into `out`.
    fn normalise_into(&self, n: &ObservationNormaliser<'_>, out: &mut [f32]) -> Result<()>;

    /// Write the normalised, int8-quantised network input into `out`.
    fn quantise_into(
        &self,
        n: &ObservationNormaliser<'_>,
        q: crate::blob::QParams,
        out: &mut [i8],
    ) -> Result<()>;
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for [f32] {}
    impl Sealed for [u8] {}
}

impl Observation for [f32] {
    fn normalise_into(&self, n: &ObservationNormaliser<'_>, out: &mut [f32]) -> Result<()> {
        n.normalise_f32(self, out)
    }

    fn quantise_into(
        &self,
        n: &ObservationNormaliser<'_>,
        q: crate::blob::QParams,
        out: &mut [i8],
    ) -> Result<()> {
        n.quantise_f32(self, q, out)
    }
}

impl Observation for [u8] {
    fn normalise_into(&self, n: &ObservationNormaliser<'_>, out: &mut [f32]) -> Result<()> {
        n.normalise_u8(self, out)
    }

    fn quantise_into(
        &self,
        n: &ObservationNormaliser<'_>,
        q: crate::blob::QParams,
        out: &mut [i8],
    ) -> Result<()> {
        n.quantise_u8(self, q, out)
    }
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

/// An activation buffer shorter than the plan says: a planning bug.
const ACTIVATION: Error = Error::KernelLength {
    what: "f32 activation buffer",
};

fn split(buf: &mut [f32], at: usize) -> Result<(&mut [f32], &mut [f32])> {
    let found = buf.len();
    buf.split_at_mut_checked(at)
        .ok_or(Error::ScratchTooSmall { needed: at, found })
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

impl Model<'_> {
    /// Run the whole network on one observation, using `scratch` (at least
    /// [`Model::scratch_len`] f32) for every intermediate value; the outputs
    /// borrow from it.
    ///
    /// Errors on a wrong observation length, a NaN or infinite input, short
    /// scratch, or a non-finite result.
    pub fn infer<'s, O: Observation + ?Sized>(
        &self,
        obs: &O,
        scratch: &'s mut [f32],
    ) -> Result<Outputs<'s>> {
        self.infer_traced(obs, scratch, &mut |_, _| {})
    }

    /// [`Model::infer`], handing every intermediate tensor to `trace` as it is
    /// computed: the normalised input, each layer's output, and each head's
    /// raw output (the sigma head before softplus). Used to calibrate int8
    /// quantisation on the exact f32 arithmetic of this crate.
    pub fn infer_traced<'s, O: Observation + ?Sized>(
        &self,
        obs: &O,
        scratch: &'s mut [f32],
        trace: &mut dyn FnMut(Stage, &[f32]),
    ) -> Result<Outputs<'s>> {
        let layout = self.check_scratch(scratch)?;
        let plan = &self.plan;
        let (mut cur, rest) = split(scratch, layout.act)?;
        let (mut next, rest) = split(rest, layout.act)?;
        let (col, rest) = split(rest, layout.col)?;
        let (mu_buf, rest) = split(rest, layout.latent)?;
        let (sigma_buf, rest) = split(rest, layout.latent)?;
        let (policy_buf, rest) = split(rest, layout.actions)?;
        let (value_buf, _) = split(rest, layout.values)?;

        obs.normalise_into(&self.normaliser(), cur)?;
        let mut len = plan.input_len;
        trace(Stage::Input, cur.get(..len).ok_or(ACTIVATION)?);
        for (index, step) in plan.steps.iter().enumerate() {
            match *step {
                Step::Conv {
                    ref shape,
                    weight,
                    bias,
                } => {
                    let out_len = shape
                        .positions()
                        .and_then(|p| p.checked_mul(shape.out_c))
                        .ok_or(Error::SizeOverflow)?;
                    let input = cur.get(..len).ok_or(ACTIVATION)?;
                    let out = next.get_mut(..out_len).ok_or(ACTIVATION)?;
                    conv2d::forward(shape, input, weight, bias, col, out)?;
                    core::mem::swap(&mut cur, &mut next);
                    len = out_len;
                }
                Step::Dense {
                    inputs,
                    outputs,
                    weight,
                    bias,
                } => {
                    let input = cur.get(..inputs).ok_or(ACTIVATION)?;
                    let out = next.get_mut(..outputs).ok_or(ACTIVATION)?;
                    dense::forward(input, weight, bias, out)?;
                    core::mem::swap(&mut cur, &mut next);
                    len = outputs;
                }
                Step::Activation { act, len: n } => {
                    activation::apply(act, cur.get_mut(..n).ok_or(ACTIVATION)?);
                }
                Step::Flatten => {}
            }
            trace(Stage::Layer(index), cur.get(..len).ok_or(ACTIVATION)?);
        }
        let features = cur.get(..plan.features).ok_or(ACTIVATION)?;

        let posterior = match plan.compressor {
            Some((mu_head, sigma_head)) => {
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
        let policy_logits = run_head(plan.policy, features, policy_buf)?;
        if let Some(p) = policy_logits {
            trace(Stage::Policy, p);
        }
        let values = run_head(plan.value, features, value_buf)?;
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

    /// The compressor's posterior and novelty bonus for one observation (see
    /// [`Model::infer`]); [`Error::NoCompressorHead`] for a policy-only model.
    pub fn posterior<'s, O: Observation + ?Sized>(
        &self,
        obs: &O,
        scratch: &'s mut [f32],
    ) -> Result<Posterior<'s>> {
        if self.plan.compressor.is_none() {
            return Err(Error::NoCompressorHead);
        }
        self.infer(obs, scratch)?
            .posterior
            .ok_or(Error::NoCompressorHead)
    }
}
