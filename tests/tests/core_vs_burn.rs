//! Property tests: random architectures, random weights and random inputs run
//! through burn (the trainer's f32 forward pass) and through cb-core (from the
//! exported blob) must agree; export -> import -> export must be byte-identical;
//! and cb-core's bonus must equal the KL term of the loss burn computes.
//!
//! Case count: `PROPTEST_CASES` (default 200, about 5 s). Run with
//! `--nocapture` to see the worst error of the run.

use std::sync::Mutex;

use burn::prelude::*;
use cb_core::blob::{Activation, Architecture, Heads, InputShape, Layer, Preprocess};
use cb_train::export::{from_blob, to_blob};
use cb_train::loss::kl_per_sample;
use cb_train::model::CbNet;
use cb_train::obs_stats::ObsStats;
use proptest::prelude::*;

/// Worst errors seen over the run: (abs, rel) for mu/sigma/KL, printed at the end.
static WORST: Mutex<(f64, f64)> = Mutex::new((0.0, 0.0));

#[derive(Debug, Clone)]
struct Case {
    arch: Architecture,
    obs_seed: u64,
}

fn activation() -> impl Strategy<Value = Activation> {
    prop_oneof![
        Just(Activation::Relu),
        (0.01f32..0.3).prop_map(|slope| Activation::LeakyRelu { slope }),
    ]
}

fn arch() -> impl Strategy<Value = Architecture> {
    let conv = (1u16..=12, 1u16..=4, 1u16..=3, 0u16..=2, activation());
    (
        1u16..=3,
        8u16..=24,
        8u16..=24,
        prop::collection::vec(conv, 1..=3),
        prop::collection::vec((1u32..=48, activation()), 0..=2),
        1u16..=64,
    )
        .prop_filter_map(
            "conv stack must fit the input",
            |(c, h, w, convs, denses, k)| {
                let (mut hh, mut ww) = (h, w);
                let mut layers = heapless::Vec::<Layer, 16>::new();
                for (out, kernel, stride, pad, act) in convs {
                    if hh + 2 * pad < kernel || ww + 2 * pad < kernel {
                        return None;
                    }
                    hh = (hh + 2 * pad - kernel) / stride + 1;
                    ww = (ww + 2 * pad - kernel) / stride + 1;
                    layers
                        .push(Layer::Conv2d {
                            out_channels: out,
                            kernel: [kernel, kernel],
                            stride: [stride, stride],
                            padding: [pad, pad],
                        })
                        .ok()?;
                    layers.push(Layer::Activation(act)).ok()?;
                }
                layers.push(Layer::Flatten).ok()?;
                for (out, act) in denses {
                    layers.push(Layer::Dense { out }).ok()?;
                    layers.push(Layer::Activation(act)).ok()?;
                }
                Some(Architecture {
                    input: InputShape {
                        channels: c,
                        height: h,
                        width: w,
                    },
                    layers,
                    heads: Heads {
                        latent: Some(k),
                        policy_actions: None,
                        value_outputs: None,
                    },
                })
            },
        )
}

fn case() -> impl Strategy<Value = Case> {
    (arch(), any::<u64>()).prop_map(|(arch, obs_seed)| Case { arch, obs_seed })
}

fn lcg(seed: u64, n: usize) -> Vec<f32> {
    let mut s = seed | 1;
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 40) as f32 / (1u64 << 24) as f32
        })
        .collect()
}

fn values<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data().try_into_vec::<f32>().unwrap()
}

/// |a - b| <= 1e-6 + 1e-5 * scale, with `scale` the magnitude of the quantity
/// (see the tolerance note in `docs/results/cb-train-property-tests.md`).
fn close(got: f32, want: f32, scale: f32, what: &str) -> Result<(), TestCaseError> {
    let err = f64::from((got - want).abs());
    let tol = 1e-6 + 1e-5 * f64::from(scale);
    let mut w = WORST.lock().unwrap();
    w.0 = w.0.max(err);
    w.1 = w.1.max(err / f64::from(want.abs()).max(1e-6));
    prop_assert!(
        err <= tol,
        "{what}: cb-core {got} vs burn {want} (tol {tol:e})"
    );
    Ok(())
}

/// One case: export, import, compare.
fn check(c: Case) -> Result<(), TestCaseError> {
    let device = Device::flex();
    let net = CbNet::new(&c.arch, None, &device).unwrap();
    let len = usize::from(c.arch.input.channels)
        * usize::from(c.arch.input.height)
        * usize::from(c.arch.input.width);
    let mut stats = ObsStats::new(len);
    stats.update(&lcg(c.obs_seed ^ 1, 4 * len));
    let pre = Preprocess {
        pixel_scale: 1.0 / 255.0,
        clip: 5.0,
    };
    let blob = to_blob(&net, &stats, pre).unwrap();
    let bytes = blob.to_bytes().unwrap();

    // export -> import -> export is byte-identical.
    let (net2, stats2) = from_blob(&blob, None, &device).unwrap();
    prop_assert_eq!(
        &to_blob(&net2, &stats2, pre).unwrap().to_bytes().unwrap(),
        &bytes
    );

    // Same observation through both.
    let obs = lcg(c.obs_seed, len);
    let x = stats.normalise(&obs, pre.clip);
    let [ch, h, w] = [
        c.arch.input.channels,
        c.arch.input.height,
        c.arch.input.width,
    ]
    .map(usize::from);
    let xt = Tensor::<4>::from_data(TensorData::new(x, [1, ch, h, w]), &device);
    let (mu_t, pre_t) = net.posterior(net.features(xt)).unwrap();
    let kl_burn = values(kl_per_sample(mu_t.clone(), pre_t.clone()))[0];
    let mu_b = values(mu_t);
    let sigma_b = values(burn::tensor::activation::softplus(pre_t, 1.0));

    let model = cb_core::Model::from_bytes(&bytes).unwrap();
    let mut scratch = vec![0.0; model.scratch_len()];
    let p = model.posterior(&obs[..], &mut scratch).unwrap();
    let mu_scale = mu_b.iter().fold(0.0f32, |a, &b| a.max(b.abs())).max(1.0);
    for (g, w) in p.mu.iter().zip(&mu_b) {
        close(*g, *w, mu_scale, "mu")?;
    }
    for (g, w) in p.sigma.iter().zip(&sigma_b) {
        close(*g, *w, w.abs().max(1.0), "sigma")?;
    }
    close(p.bonus, kl_burn, kl_burn.abs().max(1.0), "KL")?;
    Ok(())
}

#[test]
fn cb_core_matches_burn_and_blobs_round_trip() {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
        cases,
        ..ProptestConfig::default()
    });
    if let Err(e) = runner.run(&case(), check) {
        panic!("{e}");
    }
    let (abs, rel) = *WORST.lock().unwrap();
    println!("{cases} cases; worst |cb-core - burn|: {abs:.3e} absolute, {rel:.3e} relative");
}
