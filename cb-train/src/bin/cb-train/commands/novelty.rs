//! `cb-train novelty`: the static novelty experiment (Fig. 3, Fig. 4, Table 1).

use std::path::PathBuf;

use anyhow::Result;
use cb_train::novelty::experiment::{self, NoveltyConfig, RunOptions};

/// Protocol size.
#[derive(clap::ValueEnum, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// 5 x 5 grid, 2 Fig. 3 classes, 1 Fig. 4 class, 1 seed, 500 images per
    /// class (see docs/results/novelty-static.md for its run time).
    Quick,
    /// Fig. 3 on all 10 classes x 9 retention ratios x 5 seeds, Table 1
    /// and the never-seen classes with 3 seeds, 500 images per class
    /// (hours; see docs/results/novelty-static.md).
    Paper,
    /// The paper's 9 x 9 grid for both figures, all classes, 3 seeds, all
    /// images (days).
    Full,
}

/// Flags of `novelty`.
#[derive(clap::Args)]
pub struct Args {
    /// mnist or fashion-mnist (selects the paper's reference numbers too).
    #[arg(long, default_value = "mnist")]
    dataset: String,
    /// Folder with the four IDX files; defaults to data/<dataset> (filled by
    /// `data fetch`).
    #[arg(long)]
    data_dir: Option<PathBuf>,
    /// Output folder; defaults to out/novelty/<dataset>-<mode>.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Protocol size.
    #[arg(long, value_enum, default_value = "quick")]
    mode: Mode,
    /// Worker threads (cells trained at once).
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// Override: passes over the training set.
    #[arg(long)]
    epochs: Option<usize>,
    /// Override: training images per class (0 = all).
    #[arg(long)]
    per_class: Option<usize>,
    /// Override: CB's KL weight beta.
    #[arg(long)]
    beta: Option<f64>,
    /// Override: seeds of every part, comma-separated.
    #[arg(long, value_delimiter = ',')]
    seeds: Option<Vec<u64>>,
    /// Override: Adam's learning rate.
    #[arg(long)]
    lr: Option<f64>,
    /// Override: target classes of both figures, comma-separated; `none`
    /// runs neither figure (only the never-seen classes).
    #[arg(long, value_delimiter = ',')]
    targets: Option<Vec<String>>,
    /// Override, after --targets: target classes of Fig. 3 only,
    /// comma-separated; `none` skips Fig. 3 (Table 1 and the never-seen
    /// classes alone). Part of the settings, so a folder run without it
    /// needs another --out.
    #[arg(long, value_delimiter = ',')]
    fig3_targets: Option<Vec<String>>,
    /// Override: distractions (box, noise, object), comma-separated; `none`
    /// runs Fig. 3 only.
    #[arg(long, value_delimiter = ',')]
    distractions: Option<Vec<String>>,
    /// Override: classes held out whole for the never-seen-class AUROC,
    /// comma-separated; `none` skips it.
    #[arg(long, value_delimiter = ',')]
    heldout_classes: Option<Vec<String>>,
    /// Override: the methods, comma-separated (cb, cb-sigma, cb-mix,
    /// cb-agg, cb-no-kl, rnd, sim-hash; the default is all but cb-agg).
    /// Fig. 3 always runs CB and the readings of its compressor among them.
    #[arg(long, value_delimiter = ',')]
    methods: Option<Vec<cb_train::novelty::experiment::Method>>,
}

/// The experiment's settings: the mode's, then each override.
fn config(a: &Args) -> Result<NoveltyConfig> {
    let mut cfg = match a.mode {
        Mode::Quick => NoveltyConfig::quick(&a.dataset),
        Mode::Paper => NoveltyConfig::paper(&a.dataset),
        Mode::Full => NoveltyConfig::full(&a.dataset),
    };
    if let Some(e) = a.epochs {
        cfg.epochs = e;
    }
    if let Some(p) = a.per_class {
        cfg.per_class = p;
    }
    if let Some(b) = a.beta {
        cfg.beta = b;
    }
    if let Some(s) = &a.seeds {
        cfg.seeds = s.clone();
        cfg.fig3_seeds = s.clone();
    }
    if let Some(lr) = a.lr {
        cfg.lr = lr;
    }
    if let Some(t) = &a.targets {
        let t = classes("--targets", t)?;
        cfg.fig3_targets = t.clone();
        cfg.fig4_targets = t;
    }
    if let Some(t) = &a.fig3_targets {
        cfg.fig3_targets = classes("--fig3-targets", t)?;
    }
    if let Some(d) = &a.distractions {
        cfg.distractions = d
            .iter()
            .filter(|s| s.as_str() != "none")
            .map(|s| s.parse())
            .collect::<Result<_, cb_train::TrainError>>()?;
    }
    if let Some(h) = &a.heldout_classes {
        cfg.heldout_classes = classes("--heldout-classes", h)?;
    }
    if let Some(m) = &a.methods {
        cfg.methods = m.clone();
    }
    Ok(cfg)
}

/// Class numbers from a flag's values; `none` stands for no class.
fn classes(flag: &str, values: &[String]) -> Result<Vec<u8>> {
    values
        .iter()
        .filter(|s| s.as_str() != "none")
        .map(|s| {
            s.parse::<u8>()
                .map_err(|_| anyhow::anyhow!("{flag} {s:?}: not a class 0-9"))
        })
        .collect()
}

/// Run the missing cells, write the report and print Table 1 and Fig. 3.
pub fn run(a: Args) -> Result<()> {
    if !["mnist", "fashion-mnist"].contains(&a.dataset.as_str()) {
        anyhow::bail!("--dataset must be mnist or fashion-mnist");
    }
    let cfg = config(&a)?;
    let mode_name = match a.mode {
        Mode::Quick => "quick",
        Mode::Paper => "paper",
        Mode::Full => "full",
    };
    let opts = RunOptions {
        data_dir: a
            .data_dir
            .unwrap_or_else(|| PathBuf::from("data").join(&a.dataset)),
        out: a
            .out
            .unwrap_or_else(|| PathBuf::from(format!("out/novelty/{}-{mode_name}", a.dataset))),
        jobs: a.jobs,
        progress: true,
    };
    super::require_data(&opts.data_dir, &a.dataset)?;
    let s = experiment::run(&cfg, &opts)?;
    say!(
        "{}: {} of {} cells done ({} now, {:.0} s wall)",
        s.dataset,
        s.cells_done,
        s.cells_total,
        s.cells_run_now,
        s.run_seconds
    );
    if !s.table1.is_empty() {
        crate::output::say_raw(&cb_train::novelty::report::table1_markdown(&cfg, &s))?;
    }
    for c in &s.fig3 {
        say!(
            "Fig. 3 {} class {}: bonus {:?} over p_t {:?}; Spearman {:.2}, non-increasing: {}",
            c.method.label(),
            c.target,
            c.mean_kl
                .iter()
                .map(|v| (v * 100.0).round() / 100.0)
                .collect::<Vec<_>>(),
            c.p_t,
            c.spearman,
            c.non_increasing
        );
    }
    if !s.heldout.is_empty() {
        crate::output::say_raw(&cb_train::novelty::report::heldout_markdown(&s))?;
    }
    say!("report: {}", opts.out.join("report.md").display());
    Ok(())
}
