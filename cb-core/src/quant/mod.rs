//! int8 inference with TensorFlow Lite Micro's arithmetic, and the novelty
//! bonus from it two ways.
//!
//! [`QuantModel`] runs an int8 blob (see [`crate::blob`] for its tensors):
//! int8 weights read in place from the blob bytes, int8 activations, int32
//! bias and accumulators, and per-channel requantisation with
//! [`fixed::multiply_by_quantized_multiplier`], bit for bit as TFLM does it.
//! No float is used between the quantised input and the int8 head outputs.
//!
//! The conv and dense multiply-accumulate loops run at the
//! [`crate::simd`] level: [`QuantModel::infer`] and the bonus methods at
//! [`crate::simd::active`], [`QuantModel::infer_at`] and
//! [`QuantModel::infer_quantised_at`] at the one given. The scalar kernels
//! (the portable level, the firmware's) are the oracle; the AVX2 ones give the
//! same int8 outputs bit for bit.
//!
//! The observation is normalised with the blob's f32 statistics and quantised
//! once per pixel (`infer`), or supplied already quantised
//! ([`QuantModel::infer_quantised`]) by a pipeline that has no FPU.
//!
//! The bonus, from the int8 `mu` and sigma pre-activation:
//! - [`QuantModel::bonus_f32`]: dequantise both and evaluate Eq. (7) in f32
//!   with [`crate::bonus::kl_term`];
//! - [`QuantModel::bonus_fixed`]: integer-only, Q16.16 in and out
//!   ([`fixed_math`]), for cores without an FPU.

pub mod fixed;
pub mod fixed_math;
mod kernels;
mod linear;
mod plan;

use crate::arch_walk::conv_out_len;
use crate::blob::{self, Architecture, Blob, Preprocess, QParams};
use crate::bonus;
use crate::error::{Error, Result};
use crate::normalise::ObservationNormaliser;
use crate::observation::Observation;
use crate::scratch::{Layout, Regions, first, first_mut};
use crate::simd::Level;
use fixed_math::{FixedKl, Q16};
use plan::{QHead, QPlan, QStep};

/// One int8 output tensor with its quantisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QTensor<'s> {
    /// The int8 values.
    pub q: &'s [i8],
    /// Their scale and zero point.
    pub params: QParams,
}

impl QTensor<'_> {
    /// Real value of element `i`, if it exists.
    pub fn dequantise(&self, i: usize) -> Option<f32> {
        self.q.get(i).map(|&q| self.params.dequantise(q))
    }
}

/// Everything an int8 forward pass computes; heads the model lacks are `None`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuantOutputs<'s> {
    /// Posterior mean.
    pub mu: Option<QTensor<'s>>,
    /// Sigma pre-activation (sigma = softplus of it).
    pub sigma_pre: Option<QTensor<'s>>,
    /// Policy logits.
    pub policy_logits: Option<QTensor<'s>>,
    /// Value outputs.
    pub values: Option<QTensor<'s>>,
}

/// A validated int8 model borrowed from blob bytes.
#[derive(Debug, Clone)]
pub struct QuantModel<'a> {
    architecture: Architecture,
    preprocess: Preprocess,
    plan: QPlan<'a>,
    fixed_kl: Option<FixedKl>,
}

impl<'a> QuantModel<'a> {
    /// Decode and validate an int8 blob: as [`crate::Model::from_bytes`], plus
    /// element types, requantisation ranges and activation quantisation.
    /// [`Error::WrongPrecision`] for an f32 blob. Never panics, never
    /// allocates.
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Self> {
        Self::from_blob(blob::decode(bytes)?)
    }

    /// Validate an already decoded blob (see [`QuantModel::from_bytes`]).
    pub fn from_blob(blob: Blob<'a>) -> Result<Self> {
        let plan = plan::plan(&blob)?;
        let fixed_kl = match (plan.mu, plan.sigma) {
            (Some(mu), Some(sigma)) => Some(FixedKl::new(mu.out, sigma.out)?),
            _ => None,
        };
        Ok(Self {
            architecture: blob.architecture,
            preprocess: blob.preprocess,
            plan,
            fixed_kl,
        })
    }

    /// The network's architecture.
    pub fn architecture(&self) -> &Architecture {
        &self.architecture
    }

    /// The observation normaliser frozen in the blob.
    pub fn normaliser(&self) -> ObservationNormaliser<'a> {
        ObservationNormaliser::new(self.plan.mean, self.plan.std, self.preprocess)
    }

    /// Quantisation of the network input.
    pub fn input_params(&self) -> QParams {
        self.plan.input
    }

    /// Elements of one observation.
    pub fn input_len(&self) -> usize {
        self.plan.sizes.input_len
    }

    /// Trainable parameters (weights and biases).
    pub fn params(&self) -> usize {
        self.plan.sizes.params
    }

    /// Multiply-accumulates of one forward pass.
    pub fn macs(&self) -> usize {
        self.plan.sizes.macs
    }

    /// The scratch layout of the forward pass, in bytes; `None` if its total
    /// overflows (then no scratch is large enough).
    fn layout(&self) -> Option<Layout> {
        let p = &self.plan;
        Layout::new(
            p.sizes.max_activation,
            p.sizes.max_patch,
            p.mu.map_or(0, |h| h.outputs),
            p.policy.map_or(0, |h| h.outputs),
            p.value.map_or(0, |h| h.outputs),
        )
    }

    /// Bytes of int8 scratch one forward pass needs (activations, one gathered
    /// patch, head outputs): about a quarter of the f32 model's scratch.
    pub fn scratch_len(&self) -> usize {
        self.layout().map_or(usize::MAX, |l| l.total())
    }

    /// `scratch` checked against the layout and cut into its regions.
    fn regions<'s>(&self, scratch: &'s mut [i8]) -> Result<Regions<'s, i8>> {
        let layout = self.layout().ok_or(Error::ScratchTooSmall {
            needed: usize::MAX,
            found: scratch.len(),
        })?;
        layout.check(scratch)?;
        layout.split(scratch)
    }

    /// Run the network on one observation (normalised and quantised first).
    pub fn infer<'s, O: Observation + ?Sized>(
        &self,
        obs: &O,
        scratch: &'s mut [i8],
    ) -> Result<QuantOutputs<'s>> {
        self.infer_at(crate::simd::active(), obs, scratch)
    }

    /// [`QuantModel::infer`] with the conv and dense loops of `level` (a level
    /// this machine does not support runs the scalar kernels). Every level
    /// gives the same outputs, bit for bit.
    pub fn infer_at<'s, O: Observation + ?Sized>(
        &self,
        level: Level,
        obs: &O,
        scratch: &'s mut [i8],
    ) -> Result<QuantOutputs<'s>> {
        let r = self.regions(scratch)?;
        obs.quantise_into(&self.normaliser(), self.plan.input, r.cur)?;
        self.run(level, r)
    }

    /// Run the network on an input already normalised and quantised with
    /// [`QuantModel::input_params`] (no float at all).
    pub fn infer_quantised<'s>(
        &self,
        input: &[i8],
        scratch: &'s mut [i8],
    ) -> Result<QuantOutputs<'s>> {
        self.infer_quantised_at(crate::simd::active(), input, scratch)
    }

    /// [`QuantModel::infer_quantised`] with the conv and dense loops of
    /// `level` (see [`QuantModel::infer_at`]).
    pub fn infer_quantised_at<'s>(
        &self,
        level: Level,
        input: &[i8],
        scratch: &'s mut [i8],
    ) -> Result<QuantOutputs<'s>> {
        if input.len() != self.plan.sizes.input_len {
            return Err(Error::InputLength {
                expected: self.plan.sizes.input_len,
                found: input.len(),
            });
        }
        let r = self.regions(scratch)?;
        first_mut(r.cur, input.len())?.copy_from_slice(input);
        self.run(level, r)
    }

    fn run<'s>(&self, level: Level, r: Regions<'s, i8>) -> Result<QuantOutputs<'s>> {
        let (mut cur, mut next) = (r.cur, r.next);
        let mut len = self.plan.sizes.input_len;
        let mut steps = self.plan.steps.iter().peekable();
        while let Some(step) = steps.next() {
            match step {
                QStep::Conv { shape, lin } => {
                    let out_len = conv_out_len(shape)?;
                    let fusion = fuse(&mut steps, out_len, lin.out_zp);
                    let out = first_mut(next, out_len)?;
                    let x = first(cur, len)?;
                    kernels::conv2d_at(level, shape, lin, x, r.col, out, fusion.act())?;
                    core::mem::swap(&mut cur, &mut next);
                    len = out_len;
                }
                QStep::Dense {
                    inputs,
                    outputs,
                    lin,
                } => {
                    let fusion = fuse(&mut steps, *outputs, lin.out_zp);
                    let out = first_mut(next, *outputs)?;
                    let x = first(cur, *inputs)?;
                    kernels::dense_at(level, self.plan.dense, lin, x, *outputs, out, fusion.act())?;
                    core::mem::swap(&mut cur, &mut next);
                    len = *outputs;
                }
                QStep::Relu { len: n, zp } => kernels::relu(first_mut(cur, *n)?, *zp),
                QStep::Leaky {
                    len: n,
                    in_zp,
                    out_zp,
                    identity,
                    alpha,
                } => kernels::leaky_relu_layer(
                    first_mut(cur, *n)?,
                    *in_zp,
                    *out_zp,
                    *identity,
                    *alpha,
                ),
                QStep::Nothing => {}
            }
        }
        let features = first(cur, self.plan.sizes.features)?;
        let head = |h: Option<QHead<'_>>, buf: &'s mut [i8]| -> Result<Option<QTensor<'s>>> {
            match h {
                Some(h) => {
                    kernels::dense_at(
                        level,
                        self.plan.dense,
                        &h.lin,
                        features,
                        h.outputs,
                        buf,
                        kernels::Fused::Floor(i8::MIN),
                    )?;
                    Ok(Some(QTensor {
                        q: buf,
                        params: h.out,
                    }))
                }
                None => Ok(None),
            }
        };
        Ok(QuantOutputs {
            mu: head(self.plan.mu, r.mu)?,
            sigma_pre: head(self.plan.sigma, r.sigma)?,
            policy_logits: head(self.plan.policy, r.policy)?,
            values: head(self.plan.value, r.value)?,
        })
    }

    /// The bonus from the int8 network, Eq. (7) evaluated in f32 on the
    /// dequantised `mu` and sigma pre-activation.
    pub fn bonus_f32<O: Observation + ?Sized>(&self, obs: &O, scratch: &mut [i8]) -> Result<f32> {
        let out = self.infer(obs, scratch)?;
        let (mu, pre) = out.mu.zip(out.sigma_pre).ok_or(Error::NoCompressorHead)?;
        let mut total = 0.0f32;
        for (&m, &a) in mu.q.iter().zip(pre.q) {
            total += bonus::kl_term(mu.params.dequantise(m), pre.params.dequantise(a));
        }
        if total.is_finite() {
            Ok(total)
        } else {
            Err(Error::NonFiniteOutput)
        }
    }

    /// The bonus from the int8 network in fixed point (Q16.16 nats), with no
    /// float from the quantised input on.
    pub fn bonus_fixed<O: Observation + ?Sized>(&self, obs: &O, scratch: &mut [i8]) -> Result<Q16> {
        let out = self.infer(obs, scratch)?;
        self.fixed_from(out)
    }

    /// [`QuantModel::bonus_fixed`] on an already quantised input.
    pub fn bonus_fixed_quantised(&self, input: &[i8], scratch: &mut [i8]) -> Result<Q16> {
        let out = self.infer_quantised(input, scratch)?;
        self.fixed_from(out)
    }

    fn fixed_from(&self, out: QuantOutputs<'_>) -> Result<Q16> {
        let (mu, pre) = out.mu.zip(out.sigma_pre).ok_or(Error::NoCompressorHead)?;
        let kl = self.fixed_kl.as_ref().ok_or(Error::NoCompressorHead)?;
        kl.bonus(mu.q, pre.q)
    }
}

/// The activation that directly follows a layer, taken off the steps to
/// run inside the layer's output stage: owned, so that a leaky ReLU's table
/// lives for the layer's call.
// The table is the large variant on purpose: cb-core allocates nothing, and
// the table lives on the stack for one layer's call.
#[allow(clippy::large_enum_variant)]
enum Fusion {
    /// A ReLU's floor (`i8::MIN`: nothing fused).
    Floor(i8),
    /// A leaky ReLU's table.
    Table(kernels::LeakyTable),
}

impl Fusion {
    /// What the layer's kernel applies.
    fn act(&self) -> kernels::Fused<'_> {
        match self {
            Fusion::Floor(floor) => kernels::Fused::Floor(*floor),
            Fusion::Table(table) => kernels::Fused::Table(table),
        }
    }
}

/// The activation that directly follows a layer of `len` outputs with
/// output zero point `out_zp`, taken off `steps` when the layer can run it:
/// a ReLU on that zero point (on the same scale, so `max(q, zp)`), or a
/// leaky ReLU on it over more than a table's 256 entries (where a table is
/// cheaper than rescaling each value); [`Fusion::Floor`]`(i8::MIN)`, and
/// the step left for its own turn, otherwise. Bit for bit the separate
/// activation's outputs.
fn fuse<'p, 'a: 'p>(
    steps: &mut core::iter::Peekable<core::slice::Iter<'p, QStep<'a>>>,
    len: usize,
    out_zp: i32,
) -> Fusion {
    let fusion = match steps.peek() {
        Some(QStep::Relu { len: n, zp }) if *n == len && *zp == out_zp => {
            Fusion::Floor((*zp).clamp(-128, 127) as i8)
        }
        Some(QStep::Leaky {
            len: n,
            in_zp,
            out_zp: to,
            identity,
            alpha,
        }) if *n == len && *in_zp == out_zp && len > kernels::LeakyTable::ENTRIES => {
            Fusion::Table(kernels::LeakyTable::new(*in_zp, *to, *identity, *alpha))
        }
        _ => return Fusion::Floor(i8::MIN),
    };
    steps.next();
    fusion
}
