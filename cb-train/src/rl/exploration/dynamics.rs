//! Dynamics-based curiosity (Burda et al. 2019b) in a random feature space:
//! `phi` is a fixed, randomly initialised trunk; a forward model
//! `g(phi(x_t), a_t)` is trained to predict `phi(x_{t+1})`, and the bonus is
//! its mean squared error. With `bonus.dynamics_trained_encoder` the
//! features of `x_t` come from an encoder of the same shape trained with the
//! forward model, and only the target `phi(x_{t+1})` stays random.

use std::path::{Path, PathBuf};

use burn::nn::{Linear, LinearConfig};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::activation;

use super::interface::{Batch, Exploration, map_chunks, values, write_blob};
use crate::error::TrainError;
use crate::method::Method;
use crate::model::CbNet;
use crate::obs_stats::ObsStats;
use crate::rl::config::RlConfig;
use crate::rnd::{feature_heads, head};
use crate::train::{scalar, training_device};

/// Actions the forward model is conditioned on (one-hot).
const ACTIONS: usize = treasure_hunt::Action::COUNT;

/// `g`: one hidden layer of 64 on `[phi(x_t), onehot(a_t)]`.
#[derive(Module, Debug)]
pub struct ForwardModel {
    hidden: Linear,
    out: Linear,
}

impl ForwardModel {
    fn forward(&self, x: Tensor<2>) -> Tensor<2> {
        self.out.forward(activation::relu(self.hidden.forward(x)))
    }
}

/// What Dynamics trains: the forward model, and the encoder of `x_t` when it
/// is trained.
#[derive(Module, Debug)]
pub struct Learner {
    encoder: Option<CbNet>,
    model: ForwardModel,
}

/// Features, forward model, and the rollout's features cached by
/// [`Exploration::rewards`] for the training steps that follow.
pub struct DynamicsBonus {
    phi: CbNet,
    learner: Learner,
    optim: ModuleOptimizer,
    lr: f64,
    clip: f32,
    features: usize,
    cache: Option<(Vec<f32>, Vec<f32>)>,
}

impl DynamicsBonus {
    /// A random feature network of `bonus.features` outputs on the configured
    /// trunk and a fresh forward model (and, when `x_t`'s encoder is trained,
    /// a fresh encoder of the same shape).
    pub fn new(cfg: &RlConfig, seed: u64) -> Result<Self, TrainError> {
        let features = usize::from(cfg.bonus.features);
        let arch = cfg
            .net
            .architecture(cfg.world.image_side(), feature_heads(cfg.bonus.features))?;
        let device = training_device();
        let phi = CbNet::new_seeded(&arch, None, &device, seed ^ 0xD1)?
            .with_conv_kernel(cfg.net.conv)
            .valid();
        let model = crate::model::seeded(&device, seed ^ 0xD2, || {
            Ok(ForwardModel {
                hidden: LinearConfig::new(features + ACTIONS, 64).init(&device),
                out: LinearConfig::new(64, features).init(&device),
            })
        })?;
        let encoder = if cfg.bonus.dynamics_trained_encoder {
            Some(
                CbNet::new_seeded(&arch, None, &device, seed ^ 0xD3)?
                    .with_conv_kernel(cfg.net.conv),
            )
        } else {
            None
        };
        Ok(Self {
            phi,
            learner: Learner { encoder, model },
            optim: AdamConfig::new().init(),
            lr: cfg.bonus.lr,
            clip: cfg.bonus.clip,
            features,
            cache: None,
        })
    }

    /// The forward model's input for transitions `idx`: their features `phi`
    /// (`[n, features]`) beside their one-hot actions.
    fn model_input(phi: Tensor<2>, actions: &[usize], idx: &[usize], device: &Device) -> Tensor<2> {
        let data: Vec<f32> = idx.iter().flat_map(|&i| one_hot(actions[i])).collect();
        let actions = Tensor::from_data(TensorData::new(data, [idx.len(), ACTIONS]), device);
        Tensor::cat(vec![phi, actions], 1)
    }

    fn rows(&self, m: &[f32], idx: &[usize]) -> Vec<f32> {
        let f = self.features;
        idx.iter()
            .flat_map(|&i| m[i * f..(i + 1) * f].iter().copied())
            .collect()
    }
}

impl Exploration for DynamicsBonus {
    fn method(&self) -> Method {
        Method::Dynamics
    }

    fn rewards(&mut self, batch: &Batch<'_>) -> Result<Vec<f32>, TrainError> {
        let (err, phi_obs, phi_next) = self.errors(batch)?;
        self.cache = Some((phi_obs, phi_next));
        Ok(err)
    }

    fn score(&self, batch: &Batch<'_>) -> Result<Vec<f32>, TrainError> {
        Ok(self.errors(batch)?.0)
    }

    fn train_step(&mut self, batch: &Batch<'_>, idx: &[usize]) -> Result<f32, TrainError> {
        self.train_on(batch, idx)
    }

    fn export(&self, stats: &ObsStats, dir: &Path) -> Result<Vec<PathBuf>, TrainError> {
        self.export_blobs(stats, dir)
    }
}

/// Action `a` one-hot (all zeros for an index out of range).
fn one_hot(a: usize) -> [f32; ACTIONS] {
    let mut v = [0.0f32; ACTIONS];
    if let Some(slot) = v.get_mut(a) {
        *slot = 1.0;
    }
    v
}

/// Per transition of a rollout: the forward model's squared error, and the
/// features of `x_t` and of `x_{t+1}` it was computed from (row-major).
type Errors = (Vec<f32>, Vec<f32>, Vec<f32>);

impl DynamicsBonus {
    /// The forward model's squared error per transition, with the features
    /// of `x_t` and `x_{t+1}` it used.
    fn errors(&self, batch: &Batch<'_>) -> Result<Errors, TrainError> {
        let encoder = self.learner.encoder.as_ref().map(|e| e.valid());
        let phi_obs = map_chunks(batch, batch.obs_norm, |x| {
            values(head(encoder.as_ref().unwrap_or(&self.phi), x)?)
        })?;
        let phi_next = map_chunks(batch, batch.next_norm, |x| values(head(&self.phi, x)?))?;
        let device = Device::flex();
        let model = self.learner.model.valid();
        let all: Vec<usize> = (0..batch.len()).collect();
        let (n, f) = (batch.len(), self.features);
        let phi = Tensor::<2>::from_data(TensorData::new(phi_obs.clone(), [n, f]), &device);
        let x = Self::model_input(phi, batch.actions, &all, &device);
        let goal = Tensor::<2>::from_data(TensorData::new(phi_next.clone(), [n, f]), &device);
        let err = values((model.forward(x) - goal).powi_scalar(2).mean_dim(1))?;
        Ok((err, phi_obs, phi_next))
    }

    fn train_on(&mut self, batch: &Batch<'_>, idx: &[usize]) -> Result<f32, TrainError> {
        let (phi_obs, phi_next) = self.cache.as_ref().ok_or(TrainError::Internal(
            "dynamics trained before it scored the rollout",
        ))?;
        let device = training_device();
        let (n, f) = (idx.len(), self.features);
        // a trained encoder's features of x_t carry its gradient; the random
        // ones are the rollout's cached rows
        let phi = match &self.learner.encoder {
            Some(encoder) => head(encoder, batch.frames_tensor(batch.obs_norm, idx, &device))?,
            None => Tensor::from_data(TensorData::new(self.rows(phi_obs, idx), [n, f]), &device),
        };
        let x = Self::model_input(phi, batch.actions, idx, &device);
        let goal =
            Tensor::<2>::from_data(TensorData::new(self.rows(phi_next, idx), [n, f]), &device);
        let loss = (self.learner.model.forward(x) - goal)
            .powi_scalar(2)
            .mean_dim(1)
            .mean();
        let value = scalar(loss.clone());
        let grads = GradientsParams::from_grads(loss.backward(), &self.learner);
        self.learner = self.optim.step(self.lr, self.learner.clone(), grads);
        Ok(value)
    }

    /// The feature network (and a trained encoder) are cb-core blobs; the
    /// forward model is not a cb-core architecture and is left to the
    /// checkpoint.
    fn export_blobs(&self, stats: &ObsStats, dir: &Path) -> Result<Vec<PathBuf>, TrainError> {
        let mut files = vec![write_blob(
            &self.phi,
            stats,
            self.clip,
            dir.join("dynamics-features.cbnb"),
        )?];
        if let Some(encoder) = &self.learner.encoder {
            files.push(write_blob(
                &encoder.valid(),
                stats,
                self.clip,
                dir.join("dynamics-encoder.cbnb"),
            )?);
        }
        Ok(files)
    }
}
