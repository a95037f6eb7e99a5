//! The smallest proof that the trained bonus measures novelty: train CB on MNIST
//! with one class made rare, export, and score held-out digits with cb-core.

use std::path::PathBuf;

use cb_core::blob::{Activation, Architecture, Heads, InputShape, Layer, Preprocess};
use rand::seq::SliceRandom;
use rand::{SeedableRng, rngs::StdRng};
use serde::Serialize;

use crate::data::idx;
use crate::error::TrainError;
use crate::export;
use crate::train::{self, TrainConfig};

/// Settings of the demo.
#[derive(Debug, Clone)]
pub struct DemoConfig {
    /// Folder with the four MNIST IDX files.
    pub data_dir: PathBuf,
    /// Output folder (blob, checkpoint, logs, results).
    pub out: PathBuf,
    /// The class made rare.
    pub rare: u8,
    /// The common class it is compared with.
    pub common: u8,
    /// Fraction of the rare class kept in training.
    pub retain: f64,
    /// Training images used (before dropping the rare class).
    pub train_size: usize,
    /// Training settings.
    pub train: TrainConfig,
    /// Continue from this checkpoint (written by an earlier run with the same
    /// data settings) for `train.epochs` more epochs.
    pub resume: Option<PathBuf>,
    /// The demo fails unless the bonus tells the rare digit's test images
    /// from the other digits' with an AUROC above this ([`DEFAULT_MIN_AUROC`]:
    /// better than chance).
    pub min_auroc: f64,
}

/// The demo's pass mark: an AUROC above chance.
pub const DEFAULT_MIN_AUROC: f64 = 0.5;

/// The demo's KL weight: 1e-2, which with [`DEFAULT_EPOCHS`] ranked the rare
/// digit first in 3 of 3 seeds (AUROC 0.833 +- 0.007) where the authors'
/// 1e-3 at 3 epochs ranked it 3rd-4th (0.585 +- 0.024); see
/// `docs/results/novelty-cause.md`.
pub const DEFAULT_BETA: f64 = 1e-2;

/// The demo's epochs: 30, enough for the codes' second moment to come
/// close to its optimum of 1 (1.12 at beta 1e-2; 3.5 after 3 epochs at
/// 1e-3).
pub const DEFAULT_EPOCHS: usize = 30;

/// What the demo measured.
#[derive(Debug, Clone, Serialize)]
pub struct DemoResult {
    /// The rare class.
    pub rare: u8,
    /// The common class.
    pub common: u8,
    /// Training images of the rare class after dropping.
    pub rare_train_images: usize,
    /// Training images in all.
    pub train_images: usize,
    /// Mean KL (nats, computed by cb-core) on test images of each class 0..9.
    pub mean_kl_by_class: Vec<f64>,
    /// Mean KL of the rare class's test images.
    pub rare_kl: f64,
    /// Mean KL of the common class's test images.
    pub common_kl: f64,
    /// Rank of the rare class among the ten by mean KL (1 = the highest).
    pub rare_rank: usize,
    /// AUROC of the bonus for "this test image is the rare digit" against
    /// all other test digits (0.5 = chance, 1 = every rare image scores
    /// above every other).
    pub auroc: f64,
    /// Final training loss (mean of the last 20 steps).
    pub final_loss: f64,
    /// Wall time of training, seconds.
    pub train_seconds: f64,
}

/// The training images of a rare-class run: the first `train_size` training
/// images with only a `retain` share of class `rare` kept (chosen with
/// `seed`), in [0, 1].
pub struct RareSubset {
    /// Pixels, image after image.
    pub images: Vec<f32>,
    /// Labels.
    pub labels: Vec<u8>,
    /// Images of the rare class kept.
    pub rare_kept: usize,
}

/// Build the [`RareSubset`] of `train`.
pub fn rare_subset(
    train: &crate::data::idx::Split,
    train_size: usize,
    rare: u8,
    retain: f64,
    seed: u64,
) -> RareSubset {
    let mut rng = StdRng::seed_from_u64(seed ^ 0xD16_1715);
    let n = train_size.min(train.images.count);
    let rare_idx: Vec<usize> = (0..n).filter(|&i| train.labels[i] == rare).collect();
    let mut keep_rare = rare_idx.clone();
    keep_rare.shuffle(&mut rng);
    keep_rare.truncate((rare_idx.len() as f64 * retain).round() as usize);
    let kept: std::collections::HashSet<usize> = keep_rare.iter().copied().collect();
    let chosen: Vec<usize> = (0..n)
        .filter(|&i| train.labels[i] != rare || kept.contains(&i))
        .collect();
    let mut images = Vec::with_capacity(chosen.len() * 784);
    let mut labels = Vec::with_capacity(chosen.len());
    for &i in &chosen {
        images.extend(train.images.image(i).iter().map(|&p| f32::from(p) / 255.0));
        labels.push(train.labels[i]);
    }
    RareSubset {
        images,
        labels,
        rare_kept: keep_rare.len(),
    }
}

/// The compressor used on 28x28 digits: convs 16/4x4/s2 and 32/4x4/s2 with
/// leaky ReLU, flatten (800), K = 32.
pub fn mnist_compressor() -> Architecture {
    mnist_compressor_with_latent(32)
}

/// [`mnist_compressor`] with `k` latent dimensions.
pub fn mnist_compressor_with_latent(k: u16) -> Architecture {
    let leaky = Layer::Activation(Activation::LeakyRelu { slope: 0.2 });
    let conv = |out, k, s| Layer::Conv2d {
        out_channels: out,
        kernel: [k, k],
        stride: [s, s],
        padding: [0, 0],
    };
    Architecture {
        input: InputShape {
            channels: 1,
            height: 28,
            width: 28,
        },
        layers: heapless::Vec::from_slice(&[
            conv(16, 4, 2),
            leaky,
            conv(32, 4, 2),
            leaky,
            Layer::Flatten,
        ])
        .unwrap_or_default(),
        heads: Heads {
            latent: Some(k),
            policy_actions: None,
            value_outputs: None,
        },
    }
}

/// Run the demo; errors if the bonus does not tell the rare class's test
/// images from the other classes' with an AUROC above `cfg.min_auroc` (the
/// result is still written).
pub fn run(cfg: &DemoConfig) -> Result<DemoResult, TrainError> {
    if cfg.rare > 9 || cfg.common > 9 || cfg.rare == cfg.common {
        return Err(TrainError::Config(
            "--rare and --common must be different digits 0-9".into(),
        ));
    }
    if !(0.0..=1.0).contains(&cfg.min_auroc) {
        return Err(TrainError::Config("--min-auroc must be in [0, 1]".into()));
    }
    if !(0.0..=1.0).contains(&cfg.retain) {
        return Err(TrainError::Config("--retain must be in [0, 1]".into()));
    }
    let _lock = crate::out_lock::OutLock::beside(&cfg.out)?;
    // a fallback swap killed between its renames left the old folder as
    // `<out>.old`: put it back before anything reads it (e.g. --resume)
    crate::atomic_dir::recover(&cfg.out)?;
    let data = idx::load_dir(&cfg.data_dir)?;
    let arch = mnist_compressor();
    // Every input is checked before training (labels by the loader).
    data.require_image_size(
        usize::from(arch.input.height),
        usize::from(arch.input.width),
        &cfg.data_dir,
    )?;
    let previous_log = match &cfg.resume {
        Some(dir) => read_log(dir)?,
        None => Vec::new(),
    };
    let RareSubset {
        images,
        labels,
        rare_kept,
    } = rare_subset(
        &data.train,
        cfg.train_size,
        cfg.rare,
        cfg.retain,
        cfg.train.seed,
    );
    let t0 = std::time::Instant::now();
    let resume = match &cfg.resume {
        Some(dir) => {
            let (net, optim, meta) = crate::checkpoint::load(
                dir,
                burn::optim::AdamConfig::new().init(),
                &train::training_device(),
            )?;
            Some(train::Resume {
                net,
                optim,
                stats: meta.obs_stats,
                step: meta.step,
                epochs: meta.epochs,
            })
        }
        None => None,
    };
    let trained =
        train::train_classifier_from(&arch, &images, &labels, None, 10, &cfg.train, resume)?;
    let train_seconds = t0.elapsed().as_secs_f64();

    // Everything goes into a staging folder that then replaces the output
    // folder whole: a failed or killed run leaves the old results intact.
    let stage = crate::atomic_dir::staging(&cfg.out)?;
    let preprocess = Preprocess {
        clip: cfg.train.clip,
        ..Preprocess::default()
    };
    let blob = export::to_blob(&trained.net, &trained.stats, preprocess)?;
    let bytes = blob.to_bytes()?;
    crate::json_file::write_file(&stage.join("compressor.cbnb"), &bytes)?;
    let log_path = stage.join("train_log.csv");
    let mut w = crate::json_file::csv_buffer();
    for row in previous_log.iter().chain(&trained.log) {
        w.serialize(row).map_err(|e| TrainError::Data {
            path: log_path.clone(),
            reason: e.to_string(),
        })?;
    }
    crate::json_file::write_csv(&log_path, w)?;
    let meta = crate::checkpoint::Meta {
        architecture: arch.clone(),
        decoder_out: Some(10),
        obs_stats: trained.stats.clone(),
        step: trained.step,
        beta: cfg.train.beta,
        clip: cfg.train.clip,
        epochs: trained.epochs,
        files: Default::default(),
    };
    crate::checkpoint::save(
        &stage.join("checkpoint"),
        &trained.train_net,
        &trained.optim,
        &meta,
    )?;

    // Score held-out digits with cb-core, from the blob bytes.
    let model = cb_core::Model::from_bytes(&bytes)?;
    let mut scratch = vec![0.0f32; model.scratch_len()];
    let mut by_class: Vec<Vec<f64>> = vec![Vec::new(); 10];
    let test = &data.test;
    for i in 0..test.images.count {
        let p = model.posterior(test.images.image(i), &mut scratch)?;
        // labels were checked to be 0-9 on load
        by_class
            .get_mut(usize::from(test.labels[i]))
            .ok_or(TrainError::Internal("a test label outside 0-9"))?
            .push(f64::from(p.bonus));
    }
    let crate::stats::Separation {
        mean_by_class: mean_kl_by_class,
        rank: rare_rank,
        auroc,
    } = crate::stats::separation(&by_class, usize::from(cfg.rare))
        .ok_or(TrainError::Internal("rare digit outside 0-9"))?;
    let rare_kl = mean_kl_by_class[usize::from(cfg.rare)];
    let tail = trained.log.len().saturating_sub(20);
    let final_loss = trained.log[tail..]
        .iter()
        .map(|r| f64::from(r.loss))
        .sum::<f64>()
        / trained.log[tail..].len().max(1) as f64;
    let result = DemoResult {
        rare: cfg.rare,
        common: cfg.common,
        rare_train_images: rare_kept,
        train_images: labels.len(),
        rare_kl,
        common_kl: mean_kl_by_class[usize::from(cfg.common)],
        rare_rank,
        auroc,
        mean_kl_by_class,
        final_loss,
        train_seconds,
    };
    crate::json_file::write_json(&stage.join("result.json"), &result)?;
    crate::atomic_dir::commit(&stage, &cfg.out)?;
    // a NaN AUROC fails too
    if result.auroc.is_nan() || result.auroc <= cfg.min_auroc {
        return Err(TrainError::CheckFailed(format!(
            "the bonus tells the rare digit {} from the others with an AUROC of {:.3}, not above {} (it ranks {} of 10 by mean KL)",
            cfg.rare, result.auroc, cfg.min_auroc, result.rare_rank
        )));
    }
    Ok(result)
}

/// The log of the run a checkpoint belongs to: `train_log.csv` beside the
/// checkpoint folder, if there is one (a resumed run's log continues it).
fn read_log(checkpoint: &std::path::Path) -> Result<Vec<train::LogRow>, TrainError> {
    let Some(path) = checkpoint.parent().map(|p| p.join("train_log.csv")) else {
        return Ok(Vec::new());
    };
    if !path.is_file() {
        return Ok(Vec::new());
    }
    let mut r = csv::Reader::from_path(&path).map_err(|e| TrainError::Data {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    r.deserialize()
        .collect::<Result<_, _>>()
        .map_err(|e| TrainError::Data {
            path,
            reason: e.to_string(),
        })
}
