//! `cb-train novelty-demo`: CB on MNIST with one digit made rare, scored by
//! cb-core on the held-out test digits.

use std::path::PathBuf;

use anyhow::Result;
use cb_train::{novelty_demo, train::TrainConfig};

/// Flags of `novelty-demo`.
#[derive(clap::Args)]
pub struct Args {
    /// Folder with the four MNIST IDX files (.gz or raw); `data fetch`
    /// fills the default.
    #[arg(long, default_value = "data/mnist")]
    data_dir: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "out/novelty-demo")]
    out: PathBuf,
    /// The digit made rare in training.
    #[arg(long, default_value_t = 7)]
    rare: u8,
    /// The common digit it is compared with.
    #[arg(long, default_value_t = 1)]
    common: u8,
    /// Fraction of the rare digit's training images kept.
    #[arg(long, default_value_t = 0.02)]
    retain: f64,
    /// Training images used (first N of the training set).
    #[arg(long, default_value_t = 20000)]
    train_size: usize,
    /// Passes over the training images.
    #[arg(long, default_value_t = novelty_demo::DEFAULT_EPOCHS)]
    epochs: usize,
    /// KL weight beta.
    #[arg(long, default_value_t = novelty_demo::DEFAULT_BETA)]
    beta: f64,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Continue from a checkpoint of an earlier run with the same data
    /// settings (e.g. out/novelty-demo/checkpoint) for --epochs more epochs.
    #[arg(long)]
    resume: Option<PathBuf>,
    /// Fail unless the bonus tells the rare digit's test images from the
    /// other digits' with an AUROC above this (0.5 is chance).
    #[arg(long, default_value_t = novelty_demo::DEFAULT_MIN_AUROC)]
    min_auroc: f64,
}

/// Train, export, score and print the mean bonus per digit.
pub fn run(a: Args) -> Result<()> {
    super::require_data(&a.data_dir, "mnist")?;
    let cfg = novelty_demo::DemoConfig {
        data_dir: a.data_dir,
        out: a.out.clone(),
        rare: a.rare,
        common: a.common,
        retain: a.retain,
        train_size: a.train_size,
        train: TrainConfig {
            epochs: a.epochs,
            beta: a.beta,
            seed: a.seed,
            ..TrainConfig::default()
        },
        resume: a.resume,
        min_auroc: a.min_auroc,
    };
    let r = novelty_demo::run(&cfg)?;
    say!(
        "trained on {} images ({} of digit {}) in {:.1} s, final loss {:.3}",
        r.train_images,
        r.rare_train_images,
        a.rare,
        r.train_seconds,
        r.final_loss
    );
    say!("mean KL bonus on held-out test digits (cb-core, nats):");
    for (d, kl) in r.mean_kl_by_class.iter().enumerate() {
        let tag = if d == usize::from(a.rare) {
            "  <- rare"
        } else if d == usize::from(a.common) {
            "  <- common"
        } else {
            ""
        };
        say!("  digit {d}: {kl:.3}{tag}");
    }
    say!(
        "rare digit {}: rank {} of 10 by mean KL, AUROC {:.3} against the other digits' test images (pass: above {}); rare / common = {:.2}. Results in {}",
        a.rare,
        r.rare_rank,
        r.auroc,
        a.min_auroc,
        r.rare_kl / r.common_kl,
        a.out.display()
    );
    Ok(())
}
