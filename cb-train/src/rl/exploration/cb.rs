//! Curiosity-Bottleneck in the RL setting: a compressor `p(Z|x)` whose
//! latent predicts the extrinsic return through a Gaussian `q(y|z)` (squared
//! error), trained with `(y - q(z))^2 + beta * KL` (the authors' loss); the
//! bonus of `x_{t+1}` is `KL[p(Z|x_{t+1}) || N(0, I)]`. CB-std is the same
//! with the return standardised by its running mean and std; CB-sigma
//! trains as CB does and its bonus is the KL's variance part alone; CB-agg
//! trains as CB does and its bonus is the KL to the aggregate posterior of a
//! uniform sample of the frames seen so far (a learned `r(Z)`); CB-noKL is
//! trained with beta = 0 and its bonus is the summed posterior sigma.

use std::path::{Path, PathBuf};

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use burn::tensor::activation;
use cb_core::blob::Heads;
use rand::{SeedableRng, rngs::StdRng};
use rand_distr::{Distribution, StandardNormal};

use super::interface::{Batch, Exploration, map_chunks, map_frames, values, write_blob};
use super::reservoir::FrameReservoir;
use crate::error::TrainError;
use crate::loss::{Target, kl_per_sample, kl_variance_part_per_sample, vib_loss};
use crate::marginal::{AggregateFit, AggregatePosterior};
use crate::method::Method;
use crate::model::CbNet;
use crate::obs_stats::ObsStats;
use crate::rl::config::RlConfig;
use crate::train::{scalar, training_device};

/// What a CB compressor's posterior turns into as a bonus.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Reading {
    /// The whole KL from `N(0, I)` (CB, CB-std).
    Kl,
    /// The KL's variance part (CB-sigma).
    VariancePart,
    /// The KL to the aggregate posterior of the frames kept so far (CB-agg).
    Aggregate,
    /// The summed posterior sigma (CB-noKL).
    SigmaSum,
}

/// CB, CB-std, CB-sigma, CB-agg or CB-noKL.
pub struct CbBonus {
    net: CbNet,
    optim: ModuleOptimizer,
    method: Method,
    reading: Reading,
    beta: f64,
    lr: f64,
    latent: usize,
    clip: f32,
    rng: StdRng,
    /// Statistics of the extrinsic returns, when the target is normalised.
    target_stats: Option<cb_core::normalise::RunningMeanStd>,
    /// CB-agg's sample of the normalised frames `x_{t+1}` scored so far.
    reservoir: Option<FrameReservoir>,
}

impl CbBonus {
    /// A fresh compressor on the configured trunk for `method` (CB, CB-std,
    /// CB-sigma, CB-agg or CB-noKL). CB's, CB-sigma's, CB-agg's and
    /// CB-noKL's target is standardised too when the settings'
    /// `bonus.normalise_target` asks for it.
    pub fn new(cfg: &RlConfig, seed: u64, method: Method) -> Result<Self, TrainError> {
        let (reading, standardise) = match method {
            Method::Cb => (Reading::Kl, cfg.bonus.normalise_target),
            Method::CbStd => (Reading::Kl, true),
            Method::CbSigma => (Reading::VariancePart, cfg.bonus.normalise_target),
            Method::CbAgg => (Reading::Aggregate, cfg.bonus.normalise_target),
            Method::CbNoKl => (Reading::SigmaSum, cfg.bonus.normalise_target),
            other => {
                return Err(TrainError::Config(format!(
                    "{} is not a CB bonus of Treasure Hunt",
                    other.label()
                )));
            }
        };
        let heads = Heads {
            latent: Some(cfg.bonus.latent),
            policy_actions: None,
            value_outputs: None,
        };
        let arch = cfg.net.architecture(cfg.world.image_side(), heads)?;
        let net = CbNet::new_seeded(&arch, Some(1), &training_device(), seed ^ 0xCB)?
            .with_conv_kernel(cfg.net.conv);
        Ok(Self {
            net,
            optim: AdamConfig::new().init(),
            method,
            reading,
            beta: if reading == Reading::SigmaSum {
                0.0
            } else {
                cfg.bonus.beta
            },
            lr: cfg.bonus.lr,
            latent: usize::from(cfg.bonus.latent),
            clip: cfg.bonus.clip,
            rng: StdRng::seed_from_u64(seed ^ 0xCB_5EED),
            target_stats: standardise.then(cb_core::normalise::RunningMeanStd::new),
            reservoir: (reading == Reading::Aggregate).then(|| {
                let side = cfg.world.image_side();
                FrameReservoir::new(
                    side * side,
                    usize::from(cfg.bonus.aggregate_frames),
                    seed ^ 0xA66_5EED,
                )
            }),
        })
    }

    /// CB-agg's marginal: the aggregate of the current posteriors of the
    /// frames kept, or `None` while none is kept.
    fn aggregate(&self, side: usize) -> Result<Option<AggregatePosterior>, TrainError> {
        let Some(reservoir) = self.reservoir.as_ref().filter(|r| !r.is_empty()) else {
            return Ok(None);
        };
        let net = self.net.valid();
        let mut fit = AggregateFit::new(self.latent);
        map_frames(reservoir.frames(), side, |x| {
            let (mu, pre) = posterior(&net, x)?;
            let (mu, sigma) = (values(mu)?, values(activation::softplus(pre, 1.0))?);
            for (m, s) in mu
                .chunks_exact(self.latent)
                .zip(sigma.chunks_exact(self.latent))
            {
                if !fit.add(m, s) {
                    return Err(TrainError::Internal("a posterior of another length"));
                }
            }
            // nothing to collect: the posteriors went into the fit
            Ok(Vec::new())
        })?;
        Ok(fit.fit())
    }
}

/// The posterior means and sigma pre-activations of `x` under `net`.
fn posterior(net: &CbNet, x: Tensor<4>) -> Result<(Tensor<2>, Tensor<2>), TrainError> {
    net.posterior(net.features(x))
        .ok_or(TrainError::Internal("compressor without a latent head"))
}

impl Exploration for CbBonus {
    fn method(&self) -> Method {
        self.method
    }

    fn rewards(&mut self, batch: &Batch<'_>) -> Result<Vec<f32>, TrainError> {
        if let Some(stats) = &mut self.target_stats {
            stats.update(batch.ext_returns);
        }
        // CB-agg counts the rollout's own frames in its marginal, as SimHash
        // counts a frame before it scores it.
        if let Some(reservoir) = &mut self.reservoir {
            reservoir.offer(batch.next_norm);
        }
        self.score(batch)
    }

    fn score(&self, batch: &Batch<'_>) -> Result<Vec<f32>, TrainError> {
        let net = self.net.valid();
        let reading = self.reading;
        // CB-agg's marginal; before any frame is kept its `r(Z)` is the
        // prior, and it scores as CB does.
        let marginal = match reading {
            Reading::Aggregate => self.aggregate(batch.side)?,
            _ => None,
        };
        map_chunks(batch, batch.next_norm, |x| {
            let (mu, pre) = posterior(&net, x)?;
            match (reading, &marginal) {
                (Reading::Aggregate, Some(r)) => {
                    let (mu, sigma) = (values(mu)?, values(activation::softplus(pre, 1.0))?);
                    Ok(mu
                        .chunks_exact(self.latent)
                        .zip(sigma.chunks_exact(self.latent))
                        .map(|(m, s)| r.kl_variational(m, s) as f32)
                        .collect())
                }
                (Reading::Kl | Reading::Aggregate, _) => values(kl_per_sample(mu, pre)),
                (Reading::VariancePart, _) => values(kl_variance_part_per_sample(pre)),
                (Reading::SigmaSum, _) => values(activation::softplus(pre, 1.0).sum_dim(1)),
            }
        })
    }

    fn train_step(&mut self, batch: &Batch<'_>, idx: &[usize]) -> Result<f32, TrainError> {
        let device = training_device();
        // (x_t, its extrinsic lambda-return): the same function p(Z|x) then
        // scores x_{t+1}.
        let x = batch.frames_tensor(batch.obs_norm, idx, &device);
        let (mean, std) = match &self.target_stats {
            Some(s) if s.std() > 0.0 => (s.mean() as f32, s.std() as f32),
            _ => (0.0, 1.0),
        };
        let y: Vec<f32> = idx
            .iter()
            .map(|&i| (batch.ext_returns[i] - mean) / std)
            .collect();
        let y = Tensor::<2>::from_data(TensorData::new(y, [idx.len(), 1]), &device);
        let eps: Vec<f32> = (0..idx.len() * self.latent)
            .map(|_| StandardNormal.sample(&mut self.rng))
            .collect();
        let eps = Tensor::<2>::from_data(TensorData::new(eps, [idx.len(), self.latent]), &device);
        let loss = vib_loss(&self.net, x, Target::Gaussian(y), eps, self.beta)?;
        let value = scalar(loss.total.clone());
        let grads = GradientsParams::from_grads(loss.total.backward(), &self.net);
        self.net = self.optim.step(self.lr, self.net.clone(), grads);
        Ok(value)
    }

    fn export(&self, stats: &ObsStats, dir: &Path) -> Result<Vec<PathBuf>, TrainError> {
        Ok(vec![write_blob(
            &self.net.valid(),
            stats,
            self.clip,
            dir.join("compressor.cbnb"),
        )?])
    }
}
