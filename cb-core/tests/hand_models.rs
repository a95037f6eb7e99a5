//! Tiny models whose outputs were worked out by hand (in the comments), run end
//! to end: written as blobs, loaded and executed by cb-core.

use cb_blob::{OwnedBlob, OwnedTensor};
use cb_core::blob::{Activation, Architecture, Heads, InputShape, Layer, Preprocess};
use cb_core::{Error, Model};

fn t(name: &str, shape: &[usize], data: &[f32]) -> OwnedTensor {
    OwnedTensor {
        name: name.into(),
        shape: shape.into(),
        data: data.into(),
    }
}

fn arch(input: [u16; 3], layers: &[Layer], heads: Heads) -> Architecture {
    Architecture {
        input: InputShape {
            channels: input[0],
            height: input[1],
            width: input[2],
        },
        layers: heapless::Vec::from_slice(layers).unwrap(),
        heads,
    }
}

/// softplus^-1(s) = ln(e^s - 1)
fn inv_softplus(s: f64) -> f64 {
    s.exp_m1().ln()
}

fn kl(mu: f64, sigma: f64) -> f64 {
    0.5 * (mu * mu + sigma * sigma - (sigma * sigma).ln() - 1.0)
}

/// One conv. Input 1x3x3, x = [0.1 .. 0.9] row-major, normaliser mean 0.1 and
/// std 0.5 everywhere, so the network sees n = (x - 0.1) / 0.5 = [0, 0.2, .., 1.6].
/// Conv 2x2 stride 1, weights [[1, 0], [0, -1]], bias 0.5: each output is
/// n[i] - n[i + 4] + 0.5 = -0.8 + 0.5 = -0.3 (four outputs, 2x2).
/// ReLU -> [0, 0, 0, 0]? That would hide the bias: use leaky ReLU 0.5 -> -0.15.
/// Flatten (4). mu head K = 1: weights [1, 2, 3, 4], bias 0.1 -> mu = -0.15*10 + 0.1 = -1.4.
/// sigma head: weights [0, 0, 0, 1], bias b -> pre = -0.15 + b; choose
/// b = inv_softplus(2) + 0.15 so sigma = 2.
/// KL = 0.5 (1.96 + 4 - ln 4 - 1) = 1.786853...
#[test]
fn one_conv_model_by_hand() {
    let b_sigma = (inv_softplus(2.0) + 0.15) as f32;
    let blob = OwnedBlob {
        architecture: arch(
            [1, 3, 3],
            &[
                Layer::Conv2d {
                    out_channels: 1,
                    kernel: [2, 2],
                    stride: [1, 1],
                    padding: [0, 0],
                },
                Layer::Activation(Activation::LeakyRelu { slope: 0.5 }),
                Layer::Flatten,
            ],
            Heads {
                latent: Some(1),
                policy_actions: None,
                value_outputs: None,
            },
        ),
        preprocess: Preprocess {
            pixel_scale: 1.0 / 255.0,
            clip: 5.0,
        },
        tensors: vec![
            t("input.mean", &[1, 3, 3], &[0.1; 9]),
            t("input.std", &[1, 3, 3], &[0.5; 9]),
            t("layers.0.weight", &[1, 1, 2, 2], &[1.0, 0.0, 0.0, -1.0]),
            t("layers.0.bias", &[1], &[0.5]),
            t("compressor.mu.weight", &[4, 1], &[1.0, 2.0, 3.0, 4.0]),
            t("compressor.mu.bias", &[1], &[0.1]),
            t("compressor.sigma.weight", &[4, 1], &[0.0, 0.0, 0.0, 1.0]),
            t("compressor.sigma.bias", &[1], &[b_sigma]),
        ],
    };
    let bytes = blob.to_bytes().unwrap();
    let model = Model::from_bytes(&bytes).unwrap();
    assert_eq!(model.feature_len(), 4);
    assert_eq!(model.latent_len(), Some(1));
    assert_eq!(model.params(), 4 + 1 + 4 + 1 + 4 + 1);
    assert_eq!(model.macs(), 4 * 4 + 2 * 4);
    let mut scratch = vec![0.0; model.scratch_len()];
    let x: Vec<f32> = (1..=9).map(|i| i as f32 * 0.1).collect();
    let p = model.posterior(&x[..], &mut scratch).unwrap();
    assert!((p.mu[0] - (-1.4)).abs() < 1e-5, "mu {}", p.mu[0]);
    assert!((p.sigma[0] - 2.0).abs() < 1e-5, "sigma {}", p.sigma[0]);
    let want = kl(-1.4, 2.0);
    assert!(
        (f64::from(p.bonus) - want).abs() < 1e-5,
        "{} vs {want}",
        p.bonus
    );
    assert!((want - 1.786_853).abs() < 1e-6);
    assert!((p.sigma_sum() - 2.0).abs() < 1e-5);
    // mean part 0.5 * 1.4^2 = 0.98; variance part 0.5 * (4 - 1 - ln 4)
    assert!((p.kl_mean_part() - 0.98).abs() < 1e-5);
    let var_part = 0.5 * (4.0 - 1.0 - 4.0f64.ln());
    assert!((f64::from(p.kl_variance_part()) - var_part).abs() < 1e-5);
}

/// One dense layer with every head. Input 1x1x2 as raw pixels [0, 255] with
/// pixel scale 1/255, mean 0.5 and std 0.25: n = [-2, 2].
/// Flatten -> Dense 3, W = [[1, 0, 2], [0.5, -1, 1]] ([in, out]), b = [0, 1, -3]:
/// h = [-2 + 1, 0 - 2 + 1, -4 + 2 - 3] = [-1, -1, -5]; leaky ReLU 0.1 -> [-0.1, -0.1, -0.5].
/// mu (K = 2): W = [[1, 0], [0, 1], [1, 1]], b = [0, 0] -> [-0.6, -0.6].
/// sigma: W = 0, b = [inv_softplus(1), inv_softplus(0.5)] -> sigma = [1, 0.5].
/// policy (2 actions): W = [[1, -1], [1, -1], [1, -1]], b = [0.2, 0] -> [-0.5, 0.7].
/// value (1): W = [[10], [0], [0]], b = [3] -> [2].
#[test]
fn one_dense_model_with_all_heads_by_hand() {
    let s = [inv_softplus(1.0) as f32, inv_softplus(0.5) as f32];
    let blob = OwnedBlob {
        architecture: arch(
            [1, 1, 2],
            &[
                Layer::Flatten,
                Layer::Dense { out: 3 },
                Layer::Activation(Activation::LeakyRelu { slope: 0.1 }),
            ],
            Heads {
                latent: Some(2),
                policy_actions: Some(2),
                value_outputs: Some(1),
            },
        ),
        preprocess: Preprocess {
            pixel_scale: 1.0 / 255.0,
            clip: 5.0,
        },
        tensors: vec![
            t("input.mean", &[1, 1, 2], &[0.5; 2]),
            t("input.std", &[1, 1, 2], &[0.25; 2]),
            t("layers.1.weight", &[2, 3], &[1.0, 0.0, 2.0, 0.5, -1.0, 1.0]),
            t("layers.1.bias", &[3], &[0.0, 1.0, -3.0]),
            t(
                "compressor.mu.weight",
                &[3, 2],
                &[1.0, 0.0, 0.0, 1.0, 1.0, 1.0],
            ),
            t("compressor.mu.bias", &[2], &[0.0, 0.0]),
            t("compressor.sigma.weight", &[3, 2], &[0.0; 6]),
            t("compressor.sigma.bias", &[2], &s),
            t("policy.weight", &[3, 2], &[1.0, -1.0, 1.0, -1.0, 1.0, -1.0]),
            t("policy.bias", &[2], &[0.2, 0.0]),
            t("value.weight", &[3, 1], &[10.0, 0.0, 0.0]),
            t("value.bias", &[1], &[3.0]),
        ],
    };
    let bytes = blob.to_bytes().unwrap();
    let model = Model::from_bytes(&bytes).unwrap();
    let mut scratch = vec![0.0; model.scratch_len()];
    let out = model.infer(&[0u8, 255][..], &mut scratch).unwrap();
    let p = out.posterior.unwrap();
    let close = |a: &[f32], b: &[f32]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-5);
    assert!(close(p.mu, &[-0.6, -0.6]), "mu {:?}", p.mu);
    assert!(close(p.sigma, &[1.0, 0.5]), "sigma {:?}", p.sigma);
    assert!(close(out.policy_logits.unwrap(), &[-0.5, 0.7]));
    assert!(close(out.values.unwrap(), &[2.0]));
    let want = kl(-0.6, 1.0) + kl(-0.6, 0.5);
    assert!(
        (f64::from(p.bonus) - want).abs() < 1e-5,
        "{} vs {want}",
        p.bonus
    );

    // The same observation as f32 on the trainer's scale gives the same result.
    let mut scratch2 = vec![0.0; model.scratch_len()];
    let p2 = model.posterior(&[0.0f32, 1.0][..], &mut scratch2).unwrap();
    assert!((p2.bonus - p.bonus).abs() < 1e-6);
}

/// A policy-only model has no posterior.
#[test]
fn policy_only_model_runs_but_has_no_bonus() {
    let blob = OwnedBlob {
        architecture: arch(
            [1, 1, 1],
            &[Layer::Flatten],
            Heads {
                latent: None,
                policy_actions: Some(1),
                value_outputs: None,
            },
        ),
        preprocess: Preprocess::default(),
        tensors: vec![
            t("input.mean", &[1, 1, 1], &[0.0]),
            t("input.std", &[1, 1, 1], &[1.0]),
            t("policy.weight", &[1, 1], &[2.0]),
            t("policy.bias", &[1], &[1.0]),
        ],
    };
    let bytes = blob.to_bytes().unwrap();
    let model = Model::from_bytes(&bytes).unwrap();
    let mut scratch = vec![0.0; model.scratch_len()];
    let out = model.infer(&[0.5f32][..], &mut scratch).unwrap();
    assert_eq!(out.posterior, None);
    assert_eq!(out.policy_logits, Some(&[2.0f32][..]));
    assert_eq!(
        model.posterior(&[0.5f32][..], &mut scratch),
        Err(Error::NoCompressorHead)
    );
}

/// Normalised inputs are clipped to +-clip: pixel 255 with mean 0 and std 0.1
/// would be 10; it is clipped to 5, so a value head with weight 1 reads 5.
#[test]
fn normalised_input_is_clipped() {
    let blob = OwnedBlob {
        architecture: arch(
            [1, 1, 2],
            &[Layer::Flatten],
            Heads {
                latent: None,
                policy_actions: None,
                value_outputs: Some(2),
            },
        ),
        preprocess: Preprocess {
            pixel_scale: 1.0 / 255.0,
            clip: 5.0,
        },
        tensors: vec![
            t("input.mean", &[1, 1, 2], &[0.0, 1.0]),
            t("input.std", &[1, 1, 2], &[0.1, 0.1]),
            t("value.weight", &[2, 2], &[1.0, 0.0, 0.0, 1.0]),
            t("value.bias", &[2], &[0.0, 0.0]),
        ],
    };
    let bytes = blob.to_bytes().unwrap();
    let model = Model::from_bytes(&bytes).unwrap();
    let mut scratch = vec![0.0; model.scratch_len()];
    let out = model.infer(&[255u8, 0][..], &mut scratch).unwrap();
    assert_eq!(out.values, Some(&[5.0f32, -5.0][..]));
}
