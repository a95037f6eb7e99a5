//! Random Network Distillation (Burda et al. 2019), the building block both
//! experiments use: a predictor trained to match the outputs of a fixed,
//! randomly initialised target network; the bonus is the mean squared
//! difference of their outputs.
//!
//! Both networks are [`CbNet`]s with the experiment's trunk and one linear
//! head of features in the value slot ([`feature_heads`]), so they export as
//! ordinary cb-core blobs. The static experiment trains an [`RndPair`] on a
//! data set ([`crate::novelty::rnd`]); PPO trains one on its rollouts
//! ([`crate::rl::exploration`]). The same seed gives the same pair in both.

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use cb_core::blob::{Activation, Architecture, Heads, Layer};

use crate::conv_gemm::ConvKernel;
use crate::error::TrainError;
use crate::model::CbNet;
use crate::train::{scalar, training_device};

/// Seed salt of the predictor's initial weights.
const PREDICTOR_SALT: u64 = 0x52AD;
/// Seed salt of the target's weights.
const TARGET_SALT: u64 = 0x7A46;

/// Heads of a feature network: `outputs` linear outputs in the value slot.
pub fn feature_heads(outputs: u16) -> Heads {
    Heads {
        latent: None,
        policy_actions: None,
        value_outputs: Some(outputs),
    }
}

/// `trunk` with its heads replaced by [`feature_heads`]`(outputs)`.
pub fn feature_architecture(trunk: &Architecture, outputs: u16) -> Architecture {
    Architecture {
        heads: feature_heads(outputs),
        ..trunk.clone()
    }
}

/// `arch` with `count` more dense layers of `width` units (each followed by a
/// ReLU) before its heads: OpenAI's RND predictor is the target's network
/// with two more of 512 units, so that it can fit the target on familiar
/// frames.
pub fn with_extra_dense(
    arch: &Architecture,
    count: u8,
    width: u16,
) -> Result<Architecture, TrainError> {
    let mut out = arch.clone();
    for _ in 0..count {
        for layer in [
            Layer::Dense {
                out: u32::from(width),
            },
            Layer::Activation(Activation::Relu),
        ] {
            out.layers
                .push(layer)
                .map_err(|_| TrainError::Architecture("too many layers for cb-core".into()))?;
        }
    }
    Ok(out)
}

/// The features of a feature network: the output of its linear head.
pub fn head(net: &CbNet, x: Tensor<4>) -> Result<Tensor<2>, TrainError> {
    let f = net.features(x);
    net.value
        .as_ref()
        .map(|v| v.forward(f))
        .ok_or(TrainError::Internal(
            "feature network without an output head",
        ))
}

/// Mean over features of the squared difference, per sample: `[b, 1]`.
fn squared_error(prediction: Tensor<2>, goal: Tensor<2>) -> Tensor<2> {
    (prediction - goal).powi_scalar(2).mean_dim(1)
}

/// An [`RndPair`] frozen for scoring, on the inference device.
pub struct RndScorer<'a> {
    predictor: CbNet,
    target: &'a CbNet,
}

impl RndScorer<'_> {
    /// The bonus of `x`: the predictor's squared error per sample, `[b, 1]`.
    pub fn errors(&self, x: Tensor<4>) -> Result<Tensor<2>, TrainError> {
        let prediction = head(&self.predictor, x.clone())?;
        Ok(squared_error(prediction, head(self.target, x)?))
    }
}

/// A predictor (on the training device, with its Adam state) and its fixed
/// target (on the inference device).
pub struct RndPair {
    /// The predictor, trained.
    pub predictor: CbNet,
    /// The target, fixed.
    pub target: CbNet,
    optim: ModuleOptimizer,
}

impl RndPair {
    /// Fresh networks of `arch` (which carries the feature head, see
    /// [`feature_architecture`]), seeded by `seed`.
    pub fn new(arch: &Architecture, seed: u64) -> Result<Self, TrainError> {
        Self::with_predictor(arch, arch, seed)
    }

    /// A fresh target of `target` and predictor of `predictor` (the same
    /// feature head; OpenAI's RND gives the predictor more dense layers than
    /// the target, see [`with_extra_dense`]), seeded by `seed`.
    pub fn with_predictor(
        target: &Architecture,
        predictor: &Architecture,
        seed: u64,
    ) -> Result<Self, TrainError> {
        let device = training_device();
        Ok(Self {
            predictor: CbNet::new_seeded(predictor, None, &device, seed ^ PREDICTOR_SALT)?,
            target: CbNet::new_seeded(target, None, &device, seed ^ TARGET_SALT)?.valid(),
            optim: AdamConfig::new().init(),
        })
    }

    /// The pair with its convolutions computed by `kernel`.
    pub fn with_conv_kernel(mut self, kernel: ConvKernel) -> Self {
        self.predictor = self.predictor.with_conv_kernel(kernel);
        self.target = self.target.with_conv_kernel(kernel);
        self
    }

    /// The target's features of `x` (on the inference device), to train on.
    pub fn goals(&self, x: Tensor<4>) -> Result<Tensor<2>, TrainError> {
        head(&self.target, x)
    }

    /// The pair as it scores (the predictor's inference copy made once, for
    /// however many batches are scored with it).
    pub fn scorer(&self) -> RndScorer<'_> {
        RndScorer {
            predictor: self.predictor.valid(),
            target: &self.target,
        }
    }

    /// One Adam step of the predictor towards `goal` on `x` (both on the
    /// training device) with learning rate `lr`; returns the mean loss
    /// before the step.
    pub fn train_step(
        &mut self,
        x: Tensor<4>,
        goal: Tensor<2>,
        lr: f64,
    ) -> Result<f32, TrainError> {
        let loss = squared_error(head(&self.predictor, x)?, goal).mean();
        let value = scalar(loss.clone());
        let grads = GradientsParams::from_grads(loss.backward(), &self.predictor);
        self.predictor = self.optim.step(lr, self.predictor.clone(), grads);
        Ok(value)
    }
}
