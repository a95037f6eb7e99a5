//! The Curiosity-Bottleneck objective, Eq. (5) of the paper:
//! `L = E[-log q(y|z) + beta * KL[p(Z|x) || N(0, I)]]`, `z = mu + sigma * eps`.

use burn::prelude::*;
use burn::tensor::activation;

use crate::error::TrainError;
use crate::model::CbNet;

/// The authors' default weight of the KL term.
pub const DEFAULT_BETA: f64 = 1e-3;

/// The target `y` and the form of `q(y|z)`.
pub enum Target {
    /// Gaussian with fixed variance: `-log q` reduces to the squared error
    /// (the value/return regression of the RL setting). Shape `[batch, d]`.
    Gaussian(Tensor<2>),
    /// Categorical over classes: `-log q` is the cross-entropy (the
    /// classification setting of Section 5.1). Class indices, shape `[batch]`.
    Categorical(Tensor<1, Int>),
}

/// The parts of one evaluation of the loss, each a scalar tensor `[1]`.
pub struct VibLoss {
    /// `nll + beta * kl`: what is minimised.
    pub total: Tensor<1>,
    /// Mean `-log q(y|z)` (squared error or cross-entropy).
    pub nll: Tensor<1>,
    /// Mean KL of the posterior to the prior, in nats.
    pub kl: Tensor<1>,
}

/// `ln softplus(a)`, finite for all finite `a`: for `a < -20` it is `a` (to f32
/// precision), as in cb-core. The log branch sees `max(a, -20)` so its unused
/// values never reach `ln 0` (whose gradient would poison the backward pass).
pub fn ln_softplus(pre: Tensor<2>) -> Tensor<2> {
    let mask = pre.clone().lower_elem(-20.0);
    let safe = activation::softplus(pre.clone().clamp_min(-20.0), 1.0).log();
    safe.mask_where(mask, pre)
}

/// Per-sample `KL[N(mu, diag softplus(pre)^2) || N(0, I)]`, shape `[batch]`:
/// exactly the bonus cb-core computes (Eq. 7).
pub fn kl_per_sample(mu: Tensor<2>, pre: Tensor<2>) -> Tensor<1> {
    let sigma = activation::softplus(pre.clone(), 1.0);
    let terms = mu.powi_scalar(2) + sigma.powi_scalar(2) - ln_softplus(pre).mul_scalar(2.0) - 1.0;
    terms.sum_dim(1).mul_scalar(0.5).squeeze_dim(1)
}

/// Per-sample variance part of the KL, `0.5 * sum_k (sigma_k^2 - 1 - ln
/// sigma_k^2)` with `sigma = softplus(pre)`, shape `[batch]`: CB-sigma's
/// bonus, as cb-core's `Posterior::kl_variance_part`.
pub fn kl_variance_part_per_sample(pre: Tensor<2>) -> Tensor<1> {
    let sigma = activation::softplus(pre.clone(), 1.0);
    let terms = sigma.powi_scalar(2) - ln_softplus(pre).mul_scalar(2.0) - 1.0;
    terms.sum_dim(1).mul_scalar(0.5).squeeze_dim(1)
}

/// Evaluate the loss on normalised observations `x` `[batch, C, H, W]`, with
/// reparameterisation noise `eps` `[batch, K]` (standard normal; pass zeros for
/// the posterior mean). CB-noKL is the same call with `beta = 0`.
pub fn vib_loss(
    net: &CbNet,
    x: Tensor<4>,
    target: Target,
    eps: Tensor<2>,
    beta: f64,
) -> Result<VibLoss, TrainError> {
    let features = net.features(x);
    let (mu, pre) = net.posterior(features).ok_or(TrainError::Architecture(
        "the VIB loss needs a compressor head".into(),
    ))?;
    let sigma = activation::softplus(pre.clone(), 1.0);
    let z = mu.clone() + sigma * eps;
    let kl = kl_per_sample(mu, pre).mean();
    let decoder = net.decoder.as_ref().ok_or(TrainError::Architecture(
        "the VIB loss needs a decoder q(y|z)".into(),
    ))?;
    let out = decoder.forward(z);
    let nll = match target {
        Target::Gaussian(y) => (out - y).powi_scalar(2).sum_dim(1).mean(),
        Target::Categorical(classes) => {
            let [batch] = classes.dims();
            let logp = activation::log_softmax(out, 1);
            logp.gather(1, classes.reshape([batch, 1])).mean().neg()
        }
    };
    Ok(VibLoss {
        total: nll.clone() + kl.clone().mul_scalar(beta),
        nll,
        kl,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use cb_core::blob::{Architecture, Heads, InputShape, Layer};

    fn scalar(t: Tensor<1>) -> f32 {
        t.into_data().try_into_vec::<f32>().unwrap()[0]
    }

    #[test]
    fn kl_matches_the_closed_form_and_is_finite_for_extreme_pre_activations() {
        let device = Device::flex();
        // mu = 1, sigma = softplus(0) = ln 2; and a = -200 (sigma underflows).
        let mu = Tensor::<2>::from_data(TensorData::new(vec![1.0f32, 0.0], [1, 2]), &device);
        let pre = Tensor::<2>::from_data(TensorData::new(vec![0.0f32, -200.0], [1, 2]), &device);
        let got = f64::from(scalar(kl_per_sample(mu, pre)));
        let s = std::f64::consts::LN_2;
        let want = 0.5 * (1.0 + s * s - (s * s).ln() - 1.0) + 0.5 * (0.0 + 0.0 + 400.0 - 1.0);
        assert!((got - want).abs() < 1e-3, "{got} vs {want}");
    }

    #[test]
    fn the_variance_part_is_the_kl_less_its_mean_part() {
        let device = Device::flex();
        let mu = vec![1.5f32, -0.5, 0.0, 2.0];
        let pre = vec![0.3f32, -1.0, 2.0, -30.0];
        let t = |v: &[f32]| Tensor::<2>::from_data(TensorData::new(v.to_vec(), [2, 2]), &device);
        let kl = kl_per_sample(t(&mu), t(&pre))
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        let var = kl_variance_part_per_sample(t(&pre))
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        for i in 0..2 {
            let mean_part = 0.5 * (mu[2 * i].powi(2) + mu[2 * i + 1].powi(2));
            assert!((kl[i] - mean_part - var[i]).abs() < 1e-4, "{kl:?} {var:?}");
            assert!(var[i] > 0.0);
        }
    }

    #[test]
    fn gaussian_target_with_zero_noise_and_beta_zero_is_the_squared_error() {
        let device = Device::flex();
        let arch = Architecture {
            input: InputShape {
                channels: 1,
                height: 1,
                width: 2,
            },
            layers: heapless::Vec::from_slice(&[Layer::Flatten]).unwrap(),
            heads: Heads {
                latent: Some(2),
                policy_actions: None,
                value_outputs: None,
            },
        };
        let net = CbNet::new(&arch, Some(1), &device).unwrap();
        let x = Tensor::<4>::from_data(TensorData::new(vec![0.3f32, -0.7], [1, 1, 1, 2]), &device);
        let y = Tensor::<2>::from_data(TensorData::new(vec![2.0f32], [1, 1]), &device);
        let eps = Tensor::<2>::zeros([1, 2], &device);
        let parts = vib_loss(&net, x.clone(), Target::Gaussian(y), eps, 0.0).unwrap();
        // By hand: z = mu(x); prediction = decoder(z); nll = (prediction - 2)^2.
        let (mu, _) = net.posterior(net.features(x)).unwrap();
        let pred = scalar(net.decoder.as_ref().unwrap().forward(mu).reshape([1]));
        let want = (pred - 2.0).powi(2);
        assert!((scalar(parts.nll.clone()) - want).abs() < 1e-5);
        assert!((scalar(parts.total) - scalar(parts.nll)).abs() < 1e-7);
        assert!(scalar(parts.kl) > 0.0);
    }

    #[test]
    fn missing_decoder_is_an_error() {
        let device = Device::flex();
        let arch = Architecture {
            input: InputShape {
                channels: 1,
                height: 1,
                width: 1,
            },
            layers: heapless::Vec::from_slice(&[Layer::Flatten]).unwrap(),
            heads: Heads {
                latent: Some(1),
                policy_actions: None,
                value_outputs: None,
            },
        };
        let net = CbNet::new(&arch, None, &device).unwrap();
        let x = Tensor::<4>::zeros([1, 1, 1, 1], &device);
        let y = Tensor::<2>::zeros([1, 1], &device);
        let eps = Tensor::<2>::zeros([1, 1], &device);
        assert!(vib_loss(&net, x, Target::Gaussian(y), eps, 1e-3).is_err());
    }
}
