//! `cb-train novelty-probe`: does the bonus track rarity, over a grid of
//! training settings, read in several ways (see `cb_train::novelty::probe`).

use std::path::PathBuf;

use anyhow::Result;
use cb_train::novelty::probe::{self, ProbeConfig, Reading};

/// Flags of `novelty-probe`.
#[derive(clap::Args)]
pub struct Args {
    /// Folder with the four MNIST IDX files; `data fetch` fills the default.
    #[arg(long, default_value = "data/mnist")]
    data_dir: PathBuf,
    /// Output folder (finished runs are kept and skipped by a rerun).
    #[arg(long, default_value = "out/novelty-probe")]
    out: PathBuf,
    /// The digit made rare.
    #[arg(long, default_value_t = 7)]
    rare: u8,
    /// Share of the rare digit's training images kept.
    #[arg(long, default_value_t = 0.02)]
    retain: f64,
    /// Training images used (first N of the training set).
    #[arg(long, default_value_t = 20000)]
    train_size: usize,
    /// Seeds, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "0,1,2")]
    seeds: Vec<u64>,
    /// KL weights beta, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "0.001")]
    betas: Vec<f64>,
    /// Epochs, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "3")]
    epochs: Vec<usize>,
    /// Latent sizes K, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "32")]
    latents: Vec<u16>,
    /// Adam learning rates, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "0.001")]
    lrs: Vec<f64>,
    /// Runs trained at once.
    #[arg(long, default_value_t = 2)]
    jobs: usize,
}

/// Run the grid and print the summary table.
pub fn run(a: Args) -> Result<()> {
    super::require_data(&a.data_dir, "mnist")?;
    let cfg = ProbeConfig {
        data_dir: a.data_dir,
        out: a.out,
        rare: a.rare,
        retain: a.retain,
        train_size: a.train_size,
        seeds: a.seeds,
        betas: a.betas,
        epochs: a.epochs,
        latents: a.latents,
        lrs: a.lrs,
        jobs: a.jobs,
        progress: true,
    };
    let runs = probe::run(&cfg)?;
    cb_train::novelty::probe_report::write_outputs(&cfg, &runs)?;
    crate::output::say_raw(&cb_train::novelty::probe_report::summary_markdown(
        &cfg, &runs,
    ))?;
    say!(
        "{} runs; readings: {}; written: {}",
        runs.len(),
        Reading::ALL.map(Reading::key).join(", "),
        cfg.out.join("summary.md").display()
    );
    Ok(())
}
