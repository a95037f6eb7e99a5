//! cb-core against a naive f64 reference (direct loops, written independently
//! of the im2col/GEMM kernels) on seeded random architectures: convolutions with
//! random kernel, stride and padding, dense layers, every activation, all heads.

use cb_blob::OwnedBlob;
use cb_blob::random::random_blob;
use cb_core::Model;
use cb_core::blob::{Activation, Layer};
use rand::{Rng, SeedableRng, rngs::StdRng};

mod common;

/// Sizes of this file's random architectures.
const LIMITS: common::Limits = common::Limits {
    channels: 3,
    side: 20,
    conv_out: 24,
    dense_out: 40,
    latent: 64,
};

/// Naive f64 forward pass straight from the owned tensors.
struct Reference<'a>(&'a OwnedBlob);

impl Reference<'_> {
    fn t(&self, name: &str) -> Vec<f64> {
        self.0
            .tensor(name)
            .unwrap()
            .data
            .iter()
            .map(|&x| f64::from(x))
            .collect()
    }

    fn dense(&self, x: &[f64], prefix: &str) -> Vec<f64> {
        let w = self.t(&format!("{prefix}.weight"));
        let b = self.t(&format!("{prefix}.bias"));
        let out = b.len();
        (0..out)
            .map(|j| b[j] + (0..x.len()).map(|i| x[i] * w[i * out + j]).sum::<f64>())
            .collect()
    }

    /// Returns (mu, sigma, kl, logits, values).
    fn run(&self, obs: &[f32]) -> (Vec<f64>, Vec<f64>, f64, Vec<f64>, Vec<f64>) {
        let a = &self.0.architecture;
        let clip = f64::from(self.0.preprocess.clip);
        let (mean, std) = (self.t("input.mean"), self.t("input.std"));
        let mut x: Vec<f64> = obs
            .iter()
            .zip(&mean)
            .zip(&std)
            .map(|((&o, m), s)| ((f64::from(o) - m) / s).clamp(-clip, clip))
            .collect();
        let (mut c, mut h, mut w) = (
            a.input.channels as usize,
            a.input.height as usize,
            a.input.width as usize,
        );
        for (i, layer) in a.layers.iter().enumerate() {
            match *layer {
                Layer::Conv2d {
                    out_channels,
                    kernel,
                    stride,
                    padding,
                } => {
                    let wt = self.t(&format!("layers.{i}.weight"));
                    let bt = self.t(&format!("layers.{i}.bias"));
                    let [kh, kw] = kernel.map(usize::from);
                    let [sh, sw] = stride.map(usize::from);
                    let [ph, pw] = padding.map(|p| p as isize);
                    let oc = out_channels as usize;
                    let oh = (h + 2 * ph as usize - kh) / sh + 1;
                    let ow = (w + 2 * pw as usize - kw) / sw + 1;
                    let mut y = vec![0.0; oc * oh * ow];
                    for o in 0..oc {
                        for oy in 0..oh {
                            for ox in 0..ow {
                                let mut acc = bt[o];
                                for ic in 0..c {
                                    for ky in 0..kh {
                                        for kx in 0..kw {
                                            let iy = (oy * sh + ky) as isize - ph;
                                            let ix = (ox * sw + kx) as isize - pw;
                                            if iy < 0
                                                || ix < 0
                                                || iy >= h as isize
                                                || ix >= w as isize
                                            {
                                                continue;
                                            }
                                            let xv = x[ic * h * w + iy as usize * w + ix as usize];
                                            acc += xv * wt[((o * c + ic) * kh + ky) * kw + kx];
                                        }
                                    }
                                }
                                y[(o * oh + oy) * ow + ox] = acc;
                            }
                        }
                    }
                    x = y;
                    (c, h, w) = (oc, oh, ow);
                }
                Layer::Dense { .. } => {
                    x = self.dense(&x, &format!("layers.{i}"));
                }
                Layer::Flatten => {}
                Layer::Activation(act) => {
                    for v in &mut x {
                        *v = match act {
                            Activation::Identity => *v,
                            Activation::Relu => v.max(0.0),
                            Activation::LeakyRelu { slope } => {
                                if *v >= 0.0 {
                                    *v
                                } else {
                                    *v * f64::from(slope)
                                }
                            }
                        }
                    }
                }
            }
        }
        let mu = self.dense(&x, "compressor.mu");
        let pre = self.dense(&x, "compressor.sigma");
        let sigma: Vec<f64> = pre.iter().map(|&p| p.exp().ln_1p()).collect();
        let kl = mu
            .iter()
            .zip(&sigma)
            .map(|(m, s)| 0.5 * (m * m + s * s - (s * s).ln() - 1.0))
            .sum();
        let logits = if a.heads.policy_actions.is_some() {
            self.dense(&x, "policy")
        } else {
            vec![]
        };
        let values = if a.heads.value_outputs.is_some() {
            self.dense(&x, "value")
        } else {
            vec![]
        };
        (mu, sigma, kl, logits, values)
    }
}

#[test]
fn random_architectures_match_the_f64_reference() {
    // Every kernel level this machine runs, one after the other (this is the
    // only test of its binary, so the process-wide cap is ours).
    for level in cb_core::simd::supported() {
        let active = cb_core::simd::cap(Some(level));
        println!("kernels: {}", active.name());
        random_architectures_at_the_active_level();
    }
    cb_core::simd::cap(None);
}

fn random_architectures_at_the_active_level() {
    let mut rng = StdRng::seed_from_u64(2019);
    let mut worst_rel = 0.0f64;
    let mut cases = 0;
    while cases < 150 {
        let arch = common::random_arch(&mut rng, &LIMITS);
        let blob = random_blob(arch, rng.random()).unwrap();
        let bytes = blob.to_bytes().unwrap();
        cases += 1;
        let model = Model::from_bytes(&bytes).unwrap();
        let obs: Vec<f32> = (0..model.input_len())
            .map(|_| rng.random_range(0.0..1.0))
            .collect();
        let mut scratch = vec![f32::NAN; model.scratch_len()];
        let out = model.infer(&obs[..], &mut scratch).unwrap();
        let (mu, sigma, kl, logits, values) = Reference(&blob).run(&obs);
        let p = out.posterior.unwrap();
        let mut check = |got: &[f32], want: &[f64], what: &str| {
            assert_eq!(got.len(), want.len(), "{what} length");
            for (g, w) in got.iter().zip(want) {
                let err = (f64::from(*g) - w).abs();
                // f32 accumulation over up to a few thousand terms of O(1) values.
                assert!(
                    err <= 1e-4 * w.abs() + 1e-4,
                    "{what}: {g} vs {w} (case {cases})"
                );
                worst_rel = worst_rel.max(err / w.abs().max(1e-3));
            }
        };
        check(p.mu, &mu, "mu");
        check(p.sigma, &sigma, "sigma");
        check(&[p.bonus], &[kl], "kl");
        check(out.policy_logits.unwrap_or(&[]), &logits, "logits");
        check(out.values.unwrap_or(&[]), &values, "values");
    }
    println!("{cases} random architectures; worst relative error vs f64: {worst_rel:.3e}");
}
