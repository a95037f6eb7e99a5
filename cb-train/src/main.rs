//! `cb-train`: train, export and inspect Curiosity-Bottleneck models.

use std::path::PathBuf;

use anyhow::{Context, Result};
use burn::prelude::*;
use cb_core::blob::Preprocess;
use cb_train::{checkpoint, export, novelty_demo, train::TrainConfig};
use clap::{Parser, Subcommand};

/// `println!` for results: a closed stdout ends the program quietly (what
/// the command produces is written before it prints), a full one is an
/// error (see `cb_blob::fileio`).
macro_rules! say {
    ($($arg:tt)*) => {
        say_raw(&(format!($($arg)*) + "\n"))?
    };
}

/// Print `text` as it is (see [`say!`]).
fn say_raw(text: &str) -> Result<()> {
    cb_blob::fileio::print(text).context("writing to stdout")
}

#[derive(Parser)]
#[command(
    version,
    about = "Curiosity-Bottleneck trainer (burn 0.22, flex CPU backend)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train CB on MNIST with one digit made rare, export the compressor, and
    /// check with cb-core that held-out rare digits get a higher bonus.
    NoveltyDemo {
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
        #[arg(long, default_value_t = 3)]
        epochs: usize,
        /// KL weight beta.
        #[arg(long, default_value_t = cb_train::loss::DEFAULT_BETA)]
        beta: f64,
        /// Random seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Continue from a checkpoint of an earlier run with the same data
        /// settings (e.g. out/novelty-demo/checkpoint) for --epochs more epochs.
        #[arg(long)]
        resume: Option<PathBuf>,
    },
    /// Export a checkpoint's network as a cb-core blob, f32 or int8
    /// (post-training quantisation calibrated on training images, with an
    /// accuracy report on held-out images written beside the blob).
    Export {
        /// Checkpoint folder (as written by training).
        #[arg(long)]
        checkpoint: PathBuf,
        /// Blob file to write.
        #[arg(long)]
        out: PathBuf,
        /// f32 or int8.
        #[arg(long, value_enum, default_value = "f32")]
        precision: Precision,
        /// int8: IDX folder whose training images calibrate the activation
        /// ranges and whose test images are held out for the report.
        #[arg(long)]
        calibration: Option<PathBuf>,
        /// int8: calibration images (first N of the training split).
        #[arg(long, default_value_t = 1000)]
        calibration_count: usize,
        /// int8: held-out images scored (first N of the test split).
        #[arg(long, default_value_t = 10000)]
        heldout_count: usize,
    },
    /// Benchmark one forward pass at batch 1 in burn and in cb-core, in one run,
    /// for the paper's Atari-sized compressor and the small 42x42 one.
    Bench {
        /// Alternating measurement rounds per model (the median is reported).
        #[arg(long, default_value_t = 15)]
        rounds: usize,
        /// Forward passes per round.
        #[arg(long, default_value_t = 40)]
        per_round: usize,
        /// Also write the table as CSV here.
        #[arg(long)]
        csv: Option<PathBuf>,
    },
    /// Print a blob's architecture and sizes, and check that cb-core loads it.
    Inspect {
        /// The blob file.
        blob: PathBuf,
        /// Print the summary as JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// The static novelty experiment of the paper's Section 5.1: Fig. 3, the
    /// Fig. 4 heat maps and Table 1 (SDR) for CB, CB-noKL, RND and SimHash.
    /// Finished cells are kept under --out and skipped by a rerun.
    Novelty(NoveltyArgs),
    /// The Treasure Hunt experiment of the paper's Section 5.2 (Fig. 5): PPO
    /// with each exploration method under both distraction onsets. Finished
    /// runs are kept under --out and skipped by a rerun.
    TreasureHunt(TreasureHuntArgs),
    /// Environment steps per second of PPO alone and PPO + each bonus,
    /// measured one after the other in this process.
    TreasureHuntBench {
        /// TOML settings (defaults for anything not given).
        #[arg(long)]
        config: Option<PathBuf>,
        /// PPO updates timed per method and round (after one warm-up update).
        #[arg(long, default_value_t = 6)]
        updates: usize,
        /// Rounds; each runs every method once, in a rotated order.
        #[arg(long, default_value_t = 3)]
        rounds: usize,
        /// Folder for the timed runs and `bench.json`.
        #[arg(long, default_value = "out/treasure-hunt-bench")]
        out: PathBuf,
    },
    /// Data-set tools.
    Data {
        #[command(subcommand)]
        command: DataCommand,
    },
}

#[derive(Subcommand)]
enum DataCommand {
    /// Download the official IDX files and check their SHA-256.
    Fetch {
        /// mnist or fashion-mnist.
        #[arg(long)]
        dataset: String,
        /// Folder to write the four files to.
        #[arg(long)]
        dir: PathBuf,
    },
}

#[derive(clap::ValueEnum, Clone, Copy, PartialEq, Eq)]
enum Precision {
    /// 32-bit float weights and arithmetic.
    F32,
    /// int8 weights and activations, TFLM arithmetic.
    Int8,
}

#[derive(clap::ValueEnum, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// 5 x 5 grid, 2 Fig. 3 classes, 1 Fig. 4 class, 1 seed, 500 images per
    /// class (minutes; see docs/results/novelty-static.md).
    Quick,
    /// The paper's 9 x 9 grid, all classes, 3 seeds, all images (days).
    Full,
}

#[derive(clap::ValueEnum, Clone, Copy, PartialEq, Eq)]
enum RlMode {
    /// One seed, 20,480 steps per run, 500-step episodes: checks the
    /// pipeline in a few minutes.
    Smoke,
    /// Three seeds, the config's run length (36 runs).
    Standard,
}

#[derive(clap::Args)]
struct TreasureHuntArgs {
    /// Protocol size.
    #[arg(long, value_enum, default_value = "smoke")]
    mode: RlMode,
    /// TOML settings (world, ppo, bonus, net); defaults for anything not given.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Output folder; defaults to out/treasure-hunt/<mode>.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Runs trained at once.
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// Override: methods, comma-separated.
    #[arg(long, value_delimiter = ',', value_enum)]
    methods: Option<Vec<cb_train::rl::exploration::Method>>,
    /// Override: onsets (movement, location), comma-separated.
    #[arg(long, value_delimiter = ',')]
    onsets: Option<Vec<String>>,
    /// Override: seeds, comma-separated.
    #[arg(long, value_delimiter = ',')]
    seeds: Option<Vec<u64>>,
    /// Override: environment steps per run.
    #[arg(long)]
    steps: Option<u64>,
    /// Train nothing: write the report from the runs already finished.
    #[arg(long)]
    report_only: bool,
    /// Refuse settings whose estimated memory is above this many MiB.
    #[arg(long, default_value_t = cb_train::rl::config::DEFAULT_MAX_MEMORY_MIB)]
    max_memory_mib: u64,
}

#[derive(clap::Args)]
struct NoveltyArgs {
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
    /// Override: seeds, comma-separated.
    #[arg(long, value_delimiter = ',')]
    seeds: Option<Vec<u64>>,
    /// Override: target classes of both figures, comma-separated.
    #[arg(long, value_delimiter = ',')]
    targets: Option<Vec<u8>>,
    /// Override: distractions (box, noise, object), comma-separated; `none`
    /// runs Fig. 3 only.
    #[arg(long, value_delimiter = ',')]
    distractions: Option<Vec<String>>,
}

/// Errors are printed as one line with their causes (no backtrace) and exit
/// with status 1; clap reports bad flags itself with status 2.
fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// A missing data folder is a one-line error that names the command to fill it.
fn require_data(dir: &std::path::Path, dataset: &str) -> Result<()> {
    if dir.is_dir() {
        return Ok(());
    }
    anyhow::bail!(
        "no {dataset} data at {}: fetch it with `cargo run --release -p cb-train -- data fetch --dataset {dataset} --dir {}` (or pass --data-dir)",
        dir.display(),
        dir.display()
    )
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::NoveltyDemo {
            data_dir,
            out,
            rare,
            common,
            retain,
            train_size,
            epochs,
            beta,
            seed,
            resume,
        } => {
            require_data(&data_dir, "mnist")?;
            let cfg = novelty_demo::DemoConfig {
                data_dir,
                out: out.clone(),
                rare,
                common,
                retain,
                train_size,
                train: TrainConfig {
                    epochs,
                    beta,
                    seed,
                    ..TrainConfig::default()
                },
                resume,
            };
            let r = novelty_demo::run(&cfg)?;
            say!(
                "trained on {} images ({} of digit {rare}) in {:.1} s, final loss {:.3}",
                r.train_images,
                r.rare_train_images,
                r.train_seconds,
                r.final_loss
            );
            say!("mean KL bonus on held-out test digits (cb-core, nats):");
            for (d, kl) in r.mean_kl_by_class.iter().enumerate() {
                let tag = if d == usize::from(rare) {
                    "  <- rare"
                } else if d == usize::from(common) {
                    "  <- common"
                } else {
                    ""
                };
                say!("  digit {d}: {kl:.3}{tag}");
            }
            say!(
                "rare / common = {:.2}: the rare digit scores higher. Results in {}",
                r.rare_kl / r.common_kl,
                out.display()
            );
        }
        Command::Export {
            checkpoint: dir,
            out,
            precision,
            calibration,
            calibration_count,
            heldout_count,
        } => {
            if precision == Precision::Int8 && calibration.is_none() {
                anyhow::bail!(
                    "--precision int8 needs --calibration <IDX folder> (e.g. data/mnist)"
                );
            }
            let device = Device::flex();
            let (net, _, meta) =
                checkpoint::load(&dir, burn::optim::AdamConfig::new().init(), &device)?;
            let blob = export::to_blob(
                &net,
                &meta.obs_stats,
                Preprocess {
                    clip: meta.clip,
                    ..Preprocess::default()
                },
            )?;
            // Everything is computed, then written (atomically), then printed:
            // a closed stdout loses nothing.
            let (bytes, report) = match precision {
                Precision::F32 => (blob.to_bytes()?, None),
                Precision::Int8 => {
                    let data = calibration.context(
                        "--precision int8 needs --calibration <IDX folder> (e.g. data/mnist)",
                    )?;
                    let (bytes, r) = cb_train::quant_export::quantise_and_report(
                        &blob,
                        &data,
                        calibration_count,
                        heldout_count,
                    )?;
                    (bytes, Some(r))
                }
            };
            cb_train::json_file::write_file(&out, &bytes)?;
            if let Some(r) = report {
                let path = out.with_extension("report.json");
                cb_train::json_file::write_json(&path, &r)?;
                say!(
                    "int8: {} B vs f32 {} B ({:.1}%), {} parameters",
                    r.int8_bytes,
                    r.f32_bytes,
                    100.0 * r.size_ratio,
                    r.params
                );
                say!(
                    "bonus on {} held-out images (mean f32 {:.3} nats): int8 max |err| {:.4}, mean |err| {:.4}, Spearman {:.5}; integer-only Spearman {:.5}, max rel. diff to dequantised {:.2e}",
                    r.heldout_images,
                    r.mean_bonus_f32,
                    r.max_abs_error,
                    r.mean_abs_error,
                    r.spearman,
                    r.spearman_fixed,
                    r.fixed_max_rel_error
                );
                say!("report: {}", path.display());
            }
            say!("wrote {} ({} bytes)", out.display(), bytes.len());
        }
        Command::Bench {
            rounds,
            per_round,
            csv,
        } => {
            if rounds == 0 || per_round == 0 {
                anyhow::bail!("--rounds and --per-round must be at least 1");
            }
            let peak = cb_train::bench::PEAK_MACS_PER_S;
            say!(
                "peak: {:.1} GMAC/s per core (2.6 GHz nominal x 2 FMA ports x 8 AVX2 f32 lanes)",
                peak / 1e9
            );
            say!(
                "{:<12} {:>10} {:>12} {:>12} {:>8} {:>14} {:>14}",
                "model",
                "MACs",
                "burn (us)",
                "cb-core (us)",
                "ratio",
                "burn GMAC/s",
                "core GMAC/s"
            );
            let mut rows = Vec::new();
            for (name, arch) in [
                ("atari_84x84", cb_blob::random::atari_compressor()),
                ("small_42x42", cb_blob::random::small_compressor()),
            ] {
                let r = cb_train::bench::bench_model(name, &arch, rounds, per_round)?;
                let g = |us: f64| r.macs as f64 / us / 1e3;
                say!(
                    "{:<12} {:>10} {:>12.1} {:>12.1} {:>7.2}x {:>8.2} ({:>3.0}%) {:>8.2} ({:>3.0}%)",
                    r.model,
                    r.macs,
                    r.burn_us,
                    r.core_us,
                    r.burn_us / r.core_us,
                    g(r.burn_us),
                    100.0 * g(r.burn_us) * 1e9 / peak,
                    g(r.core_us),
                    100.0 * g(r.core_us) * 1e9 / peak
                );
                rows.push(r);
            }
            say!("ratio = burn latency / cb-core latency (above 1: cb-core is faster)");
            if let Some(path) = csv {
                let mut w = cb_train::json_file::csv_buffer();
                for r in &rows {
                    w.serialize(r)?;
                }
                cb_train::json_file::write_csv(&path, w)?;
            }
        }
        Command::Inspect { blob, json } => {
            let bytes = cb_blob::fileio::read_bounded(&blob, cb_blob::fileio::MAX_BLOB_BYTES)?;
            let decoded = cb_core::blob::decode(&bytes)
                .with_context(|| format!("{} is not a readable blob", blob.display()))?;
            let loads = || format!("{} does not load in cb-core", blob.display());
            let (int8, params, macs, scratch_bytes) = match decoded.precision {
                cb_core::blob::Precision::F32 => {
                    let m = cb_core::Model::from_bytes(&bytes).with_context(loads)?;
                    (false, m.params(), m.macs(), 4 * m.scratch_len())
                }
                cb_core::blob::Precision::Int8(_) => {
                    let m = cb_core::quant::QuantModel::from_bytes(&bytes).with_context(loads)?;
                    (true, m.params(), m.macs(), m.scratch_len())
                }
            };
            let a = &decoded.architecture;
            let summary = cb_train::inspect::Summary {
                file: blob.display().to_string(),
                version: decoded.version,
                precision: if int8 { "int8" } else { "f32" }.into(),
                bytes: bytes.len(),
                input: [a.input.channels, a.input.height, a.input.width].map(usize::from),
                rows: cb_train::inspect::rows(a, int8)?,
                params,
                macs,
                scratch_bytes,
            };
            if json {
                say_raw(&(serde_json::to_string_pretty(&summary)? + "\n"))?;
            } else {
                say_raw(&cb_train::inspect::table(&summary))?;
            }
        }
        Command::Novelty(args) => novelty(args)?,
        Command::TreasureHunt(args) => treasure_hunt(args)?,
        Command::TreasureHuntBench {
            config,
            updates,
            rounds,
            out,
        } => {
            let cfg = rl_config(config.as_deref())?;
            let speeds = cb_train::rl::bench::bench(
                &cfg,
                &cb_train::rl::exploration::Method::ALL,
                updates,
                rounds,
                &out.join("runs"),
            )?;
            say!(
                "| method | steps/s (median of rounds) | rounds | vs PPO alone (across runs) | \
                 update / (update - bonus) (within runs) |"
            );
            say!("| --- | ---: | --- | ---: | ---: |");
            for s in &speeds {
                let r: Vec<String> = s.rounds.iter().map(|v| format!("{v:.0}")).collect();
                say!(
                    "| {} | {:.0} | {} | {:.2}x | {:.2}x |",
                    s.method,
                    s.steps_per_sec,
                    r.join(", "),
                    s.overhead,
                    s.overhead_within
                );
            }
            cb_train::json_file::write_json(&out.join("bench.json"), &speeds)?;
            say!("written: {}", out.join("bench.json").display());
        }
        Command::Data {
            command: DataCommand::Fetch { dataset, dir },
        } => {
            let source: cb_train::data::fetch::Source = dataset.parse()?;
            for path in cb_train::data::fetch::fetch(source, &dir)? {
                say!("ok (SHA-256 verified): {}", path.display());
            }
        }
    }
    Ok(())
}

fn rl_config(path: Option<&std::path::Path>) -> Result<cb_train::rl::config::RlConfig> {
    Ok(match path {
        Some(p) => cb_train::rl::config::RlConfig::from_toml_file(p)?,
        None => cb_train::rl::config::RlConfig::default(),
    })
}

fn treasure_hunt(args: TreasureHuntArgs) -> Result<()> {
    use cb_train::rl::experiment::{self, ExperimentConfig};
    use treasure_hunt::Onset;
    let rl = rl_config(args.config.as_deref())?;
    let (mut exp, mode) = match args.mode {
        RlMode::Smoke => (ExperimentConfig::smoke(rl), "smoke"),
        RlMode::Standard => (ExperimentConfig::standard(rl), "standard"),
    };
    exp.max_memory_mib = args.max_memory_mib;
    if let Some(m) = args.methods {
        exp.methods = m;
    }
    if let Some(s) = args.seeds {
        exp.seeds = s;
    }
    if let Some(steps) = args.steps {
        exp.rl.ppo.total_steps = steps;
    }
    if let Some(o) = args.onsets {
        exp.onsets = o
            .iter()
            .map(|name| match name.parse::<Onset>() {
                // run folders are named by the onset's name, which a
                // Bernoulli onset shares across its probabilities
                Ok(Onset::Bernoulli { .. }) => anyhow::bail!(
                    "--onsets {name:?}: the experiment's onsets are none, movement and location"
                ),
                r => r.with_context(|| format!("--onsets {name:?}")),
            })
            .collect::<Result<_>>()?;
    }
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from(format!("out/treasure-hunt/{mode}")));
    let outcome = if args.report_only {
        experiment::report_only(&exp, &out)?
    } else {
        experiment::run(&exp, &out, args.jobs, true)?
    };
    say!(
        "{} of {} runs done ({} now, {:.0} s wall)",
        outcome.summaries.len(),
        outcome.total,
        outcome.run_now,
        outcome.seconds
    );
    say_raw(&outcome.table)?;
    say!("report: {}", out.join("report.md").display());
    Ok(())
}

fn novelty(args: NoveltyArgs) -> Result<()> {
    use cb_train::novelty::experiment::{self, NoveltyConfig, RunOptions};
    let mode_name = match args.mode {
        Mode::Quick => "quick",
        Mode::Full => "full",
    };
    if !["mnist", "fashion-mnist"].contains(&args.dataset.as_str()) {
        anyhow::bail!("--dataset must be mnist or fashion-mnist");
    }
    let mut cfg = match args.mode {
        Mode::Quick => NoveltyConfig::quick(&args.dataset),
        Mode::Full => NoveltyConfig::full(&args.dataset),
    };
    if let Some(e) = args.epochs {
        cfg.epochs = e;
    }
    if let Some(p) = args.per_class {
        cfg.per_class = p;
    }
    if let Some(b) = args.beta {
        cfg.beta = b;
    }
    if let Some(s) = args.seeds {
        cfg.seeds = s;
    }
    if let Some(t) = args.targets {
        cfg.fig3_targets = t.clone();
        cfg.fig4_targets = t;
    }
    if let Some(d) = args.distractions {
        cfg.distractions = d
            .iter()
            .filter(|s| s.as_str() != "none")
            .map(|s| s.parse())
            .collect::<Result<_, cb_train::TrainError>>()?;
    }
    let opts = RunOptions {
        data_dir: args
            .data_dir
            .unwrap_or_else(|| PathBuf::from("data").join(&args.dataset)),
        out: args
            .out
            .unwrap_or_else(|| PathBuf::from(format!("out/novelty/{}-{mode_name}", args.dataset))),
        jobs: args.jobs,
        progress: true,
    };
    require_data(&opts.data_dir, &args.dataset)?;
    let s = experiment::run(&cfg, &opts)?;
    say!(
        "{}: {} of {} cells done ({} now, {:.0} s wall)",
        s.dataset,
        s.cells_done,
        s.cells_total,
        s.cells_run_now,
        s.run_seconds
    );
    say_raw(&cb_train::novelty::report::table1_markdown(&cfg, &s))?;
    for c in &s.fig3 {
        say!(
            "Fig. 3 class {}: KL {:?} over p_t {:?}; Spearman {:.2}, non-increasing: {}",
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
    say!("report: {}", opts.out.join("report.md").display());
    Ok(())
}
