//! Training the compressor on labelled images (the static setting of the
//! paper's Section 5.1): `q(y|z)` categorical, VIB loss, Adam.
//!
//! (Over 400 lines: the training loop with its resume path is one job; the
//! last 175 lines are its unit tests.)

use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use cb_core::blob::Architecture;

use crate::error::TrainError;
use crate::loss::{Target, vib_loss};
use crate::model::CbNet;
use crate::obs_stats::ObsStats;
use crate::paired_order::{PairedOrder, keys_or_positions};

/// Settings of one training run, as a burn [`Config`]: `TrainConfig::new()`
/// gives the defaults, `with_epochs(..)` and the other builders change one
/// setting, and it reads and writes JSON (`save`, `load`) and prints as JSON.
#[derive(Config, Debug, PartialEq)]
pub struct TrainConfig {
    /// Passes over the training set.
    #[config(default = 3)]
    pub epochs: usize,
    /// Images per optimiser step.
    #[config(default = 128)]
    pub batch_size: usize,
    /// Adam learning rate.
    #[config(default = 1e-3)]
    pub lr: f64,
    /// KL weight (0 trains CB-noKL).
    #[config(default = "crate::loss::DEFAULT_BETA")]
    pub beta: f64,
    /// Seed of the initial weights, the batch order and the
    /// reparameterisation noise ([`crate::paired_order`]).
    #[config(default = 0)]
    pub seed: u64,
    /// Observation clip range.
    #[config(default = 5.0)]
    pub clip: f32,
    /// Show a progress bar.
    #[config(default = true)]
    pub progress: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self::new()
    }
}

/// One row of the loss log.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LogRow {
    /// Optimiser step.
    pub step: u64,
    /// Epoch.
    pub epoch: usize,
    /// Total loss.
    pub loss: f32,
    /// Cross-entropy.
    pub nll: f32,
    /// Mean KL (nats).
    pub kl: f32,
}

/// State to continue a run from (as loaded from a checkpoint with
/// [`crate::checkpoint::load`] on an autodiff device, see [`training_device`]).
pub struct Resume {
    /// The network so far.
    pub net: CbNet,
    /// Adam's moments so far.
    pub optim: ModuleOptimizer,
    /// The observation statistics the run started with.
    pub stats: ObsStats,
    /// Steps already taken.
    pub step: u64,
    /// Epochs already completed.
    pub epochs: u64,
}

/// The device training runs on: burn-flex with autodiff.
pub fn training_device() -> Device {
    Device::flex().autodiff()
}

/// A trained network with the statistics and log of its run.
pub struct Trained {
    /// The network, on the inference (non-autodiff) device.
    pub net: CbNet,
    /// The network on the training device (to save and resume from).
    pub train_net: CbNet,
    /// Observation statistics of the training set.
    pub stats: ObsStats,
    /// Loss per step.
    pub log: Vec<LogRow>,
    /// Optimiser state (for checkpoints).
    pub optim: ModuleOptimizer,
    /// Steps taken in all, including those before a resume.
    pub step: u64,
    /// Epochs completed in all, including those before a resume.
    pub epochs: u64,
}

/// The first element of a one-element tensor (NaN if it has none).
pub fn scalar(t: Tensor<1>) -> f32 {
    t.into_data()
        .try_into_vec::<f32>()
        .ok()
        .and_then(|v| v.first().copied())
        .unwrap_or(f32::NAN)
}

/// Train a CB compressor with a categorical `q(y|z)` on `images` (`n x len`
/// f32 on the trainer's scale) with `labels` in `0..classes`; each image's
/// key is its position.
pub fn train_classifier(
    arch: &Architecture,
    images: &[f32],
    labels: &[u8],
    classes: usize,
    cfg: &TrainConfig,
) -> Result<Trained, TrainError> {
    train_classifier_from(arch, images, labels, None, classes, cfg, None)
}

/// [`train_classifier`] with each image's key given (`keys`, one per
/// label, e.g. its index in the data set; `None` = its position), and
/// continuing from `resume` when given: its network, optimiser state,
/// observation statistics and step count carry on. The batch order and the
/// noise follow the keys ([`crate::paired_order`]), so runs on training
/// sets that share images share their training path over those images.
pub fn train_classifier_from(
    arch: &Architecture,
    images: &[f32],
    labels: &[u8],
    keys: Option<&[u64]>,
    classes: usize,
    cfg: &TrainConfig,
    resume: Option<Resume>,
) -> Result<Trained, TrainError> {
    let len = usize::from(arch.input.channels)
        * usize::from(arch.input.height)
        * usize::from(arch.input.width);
    if len == 0 || images.len() != labels.len() * len || labels.is_empty() {
        return Err(TrainError::InputShape(format!(
            "{} pixels for {} labels of {len} pixels each",
            images.len(),
            labels.len()
        )));
    }
    let positive_lr = cfg.lr.is_finite() && cfg.lr > 0.0;
    let valid_beta = cfg.beta.is_finite() && cfg.beta >= 0.0;
    if cfg.batch_size == 0 || cfg.epochs == 0 || !positive_lr || !valid_beta {
        return Err(TrainError::Config(
            "batch size, epochs and lr must be positive, beta >= 0".into(),
        ));
    }
    let latent = arch.heads.latent.ok_or(TrainError::Architecture(
        "the architecture has no compressor head".into(),
    ))?;
    let device = training_device();
    if let Some(&bad) = labels.iter().find(|&&l| usize::from(l) >= classes) {
        return Err(TrainError::Label {
            label: bad,
            classes,
        });
    }
    let n = labels.len();
    let keys = keys_or_positions(keys, n)?;
    let steps_per_epoch = n.div_ceil(cfg.batch_size);
    let (mut net, mut optim, stats, mut step, epochs_before) = match resume {
        Some(r) => {
            if r.net.arch != *arch || r.stats.len() != len {
                return Err(TrainError::Resume(
                    "the checkpoint is for another architecture".into(),
                ));
            }
            let more = (steps_per_epoch as u64).saturating_mul(cfg.epochs as u64);
            if r.step.checked_add(more).is_none()
                || r.epochs.checked_add(cfg.epochs as u64).is_none()
            {
                return Err(TrainError::Resume(format!(
                    "the checkpoint's step {} (epoch {}) leaves no room for {more} more steps",
                    r.step, r.epochs
                )));
            }
            (r.net, r.optim, r.stats, r.step, r.epochs)
        }
        None => {
            let mut stats = ObsStats::new(len);
            stats.update(images);
            let net = CbNet::new_seeded(arch, Some(classes), &device, cfg.seed ^ 0xC0DE)?;
            (net, AdamConfig::new().init(), stats, 0, 0)
        }
    };
    let normalised = stats.normalise(images, cfg.clip);
    let schedule = PairedOrder::new(cfg.seed);
    let bar = crate::progress::bar(
        cfg.progress,
        (steps_per_epoch * cfg.epochs) as u64,
        "train",
        "steps",
    )?;
    let mut log = Vec::new();
    let [c, h, w] = [arch.input.channels, arch.input.height, arch.input.width].map(usize::from);
    let k = usize::from(latent);
    for epoch in 0..cfg.epochs {
        let absolute = epochs_before + epoch as u64;
        let order = schedule.epoch_order(absolute, &keys);
        for batch in order.chunks(cfg.batch_size) {
            let b = batch.len();
            let mut x = Vec::with_capacity(b * len);
            let mut y = Vec::with_capacity(b);
            for &i in batch {
                x.extend_from_slice(&normalised[i * len..(i + 1) * len]);
                y.push(i64::from(labels[i]));
            }
            let mut eps = vec![0.0f32; b * k];
            for (&i, e) in batch.iter().zip(eps.chunks_exact_mut(k)) {
                schedule.noise(absolute, keys[i], e);
            }
            let xt = Tensor::<4>::from_data(TensorData::new(x, [b, c, h, w]), &device);
            let yt = Tensor::<1, Int>::from_data(TensorData::new(y, [b]), &device);
            let et = Tensor::<2>::from_data(TensorData::new(eps, [b, k]), &device);
            let parts = vib_loss(&net, xt, Target::Categorical(yt), et, cfg.beta)?;
            let row = LogRow {
                step,
                epoch: absolute as usize,
                loss: scalar(parts.total.clone()),
                nll: scalar(parts.nll),
                kl: scalar(parts.kl),
            };
            if !row.loss.is_finite() {
                return Err(TrainError::Diverged { step, what: "loss" });
            }
            let grads = GradientsParams::from_grads(parts.total.backward(), &net);
            net = optim.step(cfg.lr, net, grads);
            bar.set_message(format!("loss {:.3} kl {:.2}", row.loss, row.kl));
            bar.inc(1);
            log.push(row);
            step += 1;
        }
    }
    bar.finish_and_clear();
    Ok(Trained {
        net: net.valid(),
        train_net: net,
        stats,
        log,
        optim,
        step,
        epochs: epochs_before + cfg.epochs as u64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_settings_are_a_burn_config_with_the_documented_defaults() {
        let d = TrainConfig::default();
        assert_eq!(
            (d.epochs, d.batch_size, d.seed, d.progress),
            (3, 128, 0, true)
        );
        assert_eq!(
            (d.lr, d.beta, d.clip),
            (1e-3, crate::loss::DEFAULT_BETA, 5.0)
        );
        let c = TrainConfig::new().with_epochs(7).with_beta(0.0);
        assert_eq!((c.epochs, c.beta, c.batch_size), (7, 0.0, 128));
        // Display is the JSON burn's `Config::load` reads back.
        let back: TrainConfig = serde_json::from_str(&c.to_string()).unwrap();
        assert_eq!(back, c);
    }
    use cb_core::blob::{Activation, Heads, InputShape, Layer};

    /// 1x6x6 images: class 0 dark, class 1 bright, each with pixel jitter.
    fn toy() -> (Architecture, Vec<f32>, Vec<u8>) {
        let arch = Architecture {
            input: InputShape {
                channels: 1,
                height: 6,
                width: 6,
            },
            layers: heapless::Vec::from_slice(&[
                Layer::Conv2d {
                    out_channels: 4,
                    kernel: [3, 3],
                    stride: [1, 1],
                    padding: [0, 0],
                },
                Layer::Activation(Activation::Relu),
                Layer::Flatten,
            ])
            .unwrap(),
            heads: Heads {
                latent: Some(4),
                policy_actions: None,
                value_outputs: None,
            },
        };
        let mut images = Vec::new();
        let mut labels = Vec::new();
        for i in 0..256u32 {
            let class = (i % 2) as u8;
            for p in 0..36u32 {
                let jitter = ((i * 31 + p * 17) % 13) as f32 / 100.0;
                images.push(if class == 0 {
                    0.1 + jitter
                } else {
                    0.8 - jitter
                });
            }
            labels.push(class);
        }
        (arch, images, labels)
    }

    #[test]
    fn resuming_from_a_checkpoint_continues_the_run() {
        let (arch, images, labels) = toy();
        let cfg = TrainConfig {
            epochs: 4,
            batch_size: 32,
            lr: 1e-2,
            progress: false,
            ..TrainConfig::default()
        };
        let first = train_classifier(&arch, &images, &labels, 2, &cfg).unwrap();
        assert_eq!(first.step, 32);
        let dir = tempfile::tempdir().unwrap();
        let ck = dir.path().join("ck");
        let meta = crate::checkpoint::Meta {
            architecture: arch.clone(),
            decoder_out: Some(2),
            obs_stats: first.stats.clone(),
            step: first.step,
            beta: cfg.beta,
            clip: cfg.clip,
            epochs: first.epochs,
            files: Default::default(),
        };
        crate::checkpoint::save(&ck, &first.train_net, &first.optim, &meta).unwrap();
        let (net, optim, meta) =
            crate::checkpoint::load(&ck, AdamConfig::new().init(), &training_device()).unwrap();
        let resume = Resume {
            net,
            optim,
            stats: meta.obs_stats,
            step: meta.step,
            epochs: meta.epochs,
        };
        let second =
            train_classifier_from(&arch, &images, &labels, None, 2, &cfg, Some(resume)).unwrap();
        assert_eq!(second.step, 64);
        assert_eq!(second.log[0].step, 32);
        assert_eq!(second.log[0].epoch, 4, "the epochs continue too");
        assert_eq!(second.epochs, 8);
        // ... and exactly as an uninterrupted run of 8 epochs: the order and
        // the noise follow the absolute epoch.
        let whole =
            train_classifier(&arch, &images, &labels, 2, &cfg.clone().with_epochs(8)).unwrap();
        let joined: Vec<f32> = first
            .log
            .iter()
            .chain(&second.log)
            .map(|r| r.loss)
            .collect();
        let straight: Vec<f32> = whole.log.iter().map(|r| r.loss).collect();
        assert_eq!(joined.len(), straight.len());
        for (a, b) in joined.iter().zip(&straight) {
            assert!((a - b).abs() <= 1e-5 * b.abs().max(1.0), "{a} vs {b}");
        }
        // The resumed run starts where the first ended, not from a fresh
        // network: its first loss is well below the first run's first loss.
        let start = first.log[0].loss;
        let resumed = second.log[0].loss;
        let end = first.log.last().unwrap().loss;
        assert!(
            resumed < 0.5 * start,
            "first {start}, end {end}, resumed {resumed}"
        );

        // a damaged or swapped file is refused on load
        let load = || crate::checkpoint::load(&ck, AdamConfig::new().init(), &training_device());
        let model = ck.join("model.bpk");
        let good = std::fs::read(&model).unwrap();
        let mut bad = good.clone();
        let mid = bad.len() / 2;
        bad[mid] ^= 1;
        std::fs::write(&model, &bad).unwrap();
        let e = load().err().unwrap().to_string();
        assert!(e.contains("model.bpk is damaged"), "{e}");
        std::fs::write(&model, &good).unwrap();
        std::fs::copy(&model, ck.join("optim.bpk")).unwrap();
        let e = load().err().unwrap().to_string();
        assert!(e.contains("optim.bpk is damaged or replaced"), "{e}");

        // a step counter at its end is refused, not wrapped
        let resume = Resume {
            net: first.train_net.clone(),
            optim: AdamConfig::new().init(),
            stats: first.stats.clone(),
            step: u64::MAX,
            epochs: 1,
        };
        let e = train_classifier_from(&arch, &images, &labels, None, 2, &cfg, Some(resume))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("leaves no room"), "{e}");
    }

    #[test]
    fn a_diverging_run_says_so_with_its_step() {
        let (arch, images, labels) = toy();
        let cfg = TrainConfig {
            beta: 1e300,
            progress: false,
            ..TrainConfig::default()
        };
        let e = train_classifier(&arch, &images, &labels, 2, &cfg)
            .err()
            .unwrap();
        assert!(matches!(e, TrainError::Diverged { step: 0, .. }), "{e}");
        let bad_label = vec![5u8; labels.len()];
        let e = train_classifier(&arch, &images, &bad_label, 2, &cfg)
            .err()
            .unwrap();
        assert!(e.to_string().contains("label 5"), "{e}");
    }

    #[test]
    fn bad_configuration_is_an_error() {
        let (arch, images, labels) = toy();
        let cfg = TrainConfig {
            lr: f64::NAN,
            ..TrainConfig::default()
        };
        assert!(train_classifier(&arch, &images, &labels, 2, &cfg).is_err());
        let short_keys = [0u64; 3];
        let e = train_classifier_from(
            &arch,
            &images,
            &labels,
            Some(&short_keys),
            2,
            &TrainConfig::default(),
            None,
        )
        .err()
        .unwrap();
        assert!(e.to_string().contains("3 keys for"), "{e}");
        assert!(
            train_classifier(&arch, &images[1..], &labels, 2, &TrainConfig::default()).is_err()
        );
    }
}
