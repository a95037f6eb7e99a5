//! `cb-train treasure-hunt` and `treasure-hunt-bench`: PPO with each
//! exploration method on Treasure Hunt, and its speed per method.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use cb_train::conv_gemm::ConvKernel;
use cb_train::rl::bench::Setup;
use cb_train::rl::config::{ActorKind, DEFAULT_MAX_MEMORY_MIB, RlConfig};
use cb_train::rl::experiment::{self, ExperimentConfig};
use cb_train::rl::exploration::Method;
use treasure_hunt::Onset;

/// Protocol size of `treasure-hunt`.
#[derive(clap::ValueEnum, Clone, Copy, PartialEq, Eq)]
enum Mode {
    /// One seed, 20,480 steps per run, 500-step episodes: checks the
    /// pipeline in a few minutes.
    Smoke,
    /// Three seeds, the config's run length: the paper's six methods and
    /// CB-std, both onsets (42 runs).
    Standard,
}

/// Flags of `treasure-hunt`.
#[derive(clap::Args)]
pub struct Args {
    /// Protocol size.
    #[arg(long, value_enum, default_value = "smoke")]
    mode: Mode,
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
    methods: Option<Vec<Method>>,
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
    #[arg(long, default_value_t = DEFAULT_MAX_MEMORY_MIB)]
    max_memory_mib: u64,
}

/// Flags of `treasure-hunt-bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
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
    /// What computes the rollout's actions, comma-separated (cb-core, burn):
    /// each method runs with each actor and convolution.
    #[arg(long, value_delimiter = ',', default_value = "cb-core")]
    actors: Vec<String>,
    /// What computes the convolutions in burn, comma-separated (gemm: im2col
    /// and one matrix product; burn: burn's own convolution).
    #[arg(long, value_delimiter = ',', value_enum, default_value = "gemm,burn")]
    convs: Vec<ConvKernel>,
    /// Whether the exploration model trains on its own thread beside the
    /// policy (`ppo.bonus_thread`), comma-separated (true, false): each
    /// method runs with each.
    #[arg(long, value_delimiter = ',', default_value = "true")]
    bonus_threads: Vec<bool>,
    /// Methods timed beside PPO alone (always timed), comma-separated.
    #[arg(long, value_delimiter = ',', value_enum)]
    methods: Option<Vec<Method>>,
}

/// The settings file, or the defaults.
fn rl_config(path: Option<&Path>) -> Result<RlConfig> {
    Ok(match path {
        Some(p) => RlConfig::from_toml_file(p)?,
        None => RlConfig::default(),
    })
}

/// The experiment's onsets from their names: a Bernoulli onset is refused,
/// since run folders are named by the onset's name, which a Bernoulli onset
/// shares across its probabilities.
fn onsets(names: &[String]) -> Result<Vec<Onset>> {
    names
        .iter()
        .map(|name| match name.parse::<Onset>() {
            Ok(Onset::Bernoulli { .. }) => anyhow::bail!(
                "--onsets {name:?}: the experiment's onsets are none, movement and location"
            ),
            r => r.with_context(|| format!("--onsets {name:?}")),
        })
        .collect()
}

/// Run (or report) the experiment and print its table.
pub fn run(a: Args) -> Result<()> {
    let rl = rl_config(a.config.as_deref())?;
    let (mut exp, mode) = match a.mode {
        Mode::Smoke => (ExperimentConfig::smoke(rl), "smoke"),
        Mode::Standard => (ExperimentConfig::standard(rl), "standard"),
    };
    exp.max_memory_mib = a.max_memory_mib;
    if let Some(m) = a.methods {
        exp.methods = m;
    }
    if let Some(s) = a.seeds {
        exp.seeds = s;
    }
    if let Some(steps) = a.steps {
        exp.rl.ppo.total_steps = steps;
    }
    if let Some(o) = a.onsets {
        exp.onsets = onsets(&o)?;
    }
    let out = a
        .out
        .unwrap_or_else(|| PathBuf::from(format!("out/treasure-hunt/{mode}")));
    let outcome = if a.report_only {
        experiment::report_only(&exp, &out)?
    } else {
        experiment::run(&exp, &out, a.jobs, true)?
    };
    say!(
        "{} of {} runs done ({} now, {:.0} s wall)",
        outcome.summaries.len(),
        outcome.total,
        outcome.run_now,
        outcome.seconds
    );
    crate::output::say_raw(&outcome.table)?;
    say!("report: {}", out.join("report.md").display());
    Ok(())
}

/// Time every method and print the table (and write `bench.json`).
pub fn bench(a: BenchArgs) -> Result<()> {
    let cfg = rl_config(a.config.as_deref())?;
    let actors = a
        .actors
        .iter()
        .map(|s| s.parse::<ActorKind>())
        .collect::<Result<Vec<_>, _>>()?;
    let mut setups = Vec::new();
    for &actor in &actors {
        for &conv in &a.convs {
            for &bonus_thread in &a.bonus_threads {
                setups.push(Setup {
                    actor,
                    conv,
                    bonus_thread,
                });
            }
        }
    }
    let methods = a.methods.unwrap_or_else(|| Method::TREASURE_HUNT.to_vec());
    let speeds = cb_train::rl::bench::bench(
        &cfg,
        &methods,
        &setups,
        a.updates,
        a.rounds,
        &a.out.join("runs"),
    )?;
    say!(
        "| method | actor | conv | bonus thread | steps/s (median of rounds) | rounds | \
         vs PPO alone (across runs) | update / (update - bonus) (within runs) | rollout share |"
    );
    say!("| --- | --- | --- | --- | ---: | --- | ---: | ---: | ---: |");
    for s in &speeds {
        let r: Vec<String> = s.rounds.iter().map(|v| format!("{v:.0}")).collect();
        say!(
            "| {} | {} | {} | {} | {:.0} | {} | {:.2}x | {:.2}x | {:.0}% |",
            s.method,
            s.actor.key(),
            s.conv.key(),
            if s.bonus_thread { "yes" } else { "no" },
            s.steps_per_sec,
            r.join(", "),
            s.overhead,
            s.overhead_within,
            100.0 * s.rollout_share
        );
    }
    let path = a.out.join("bench.json");
    cb_train::json_file::write_json(&path, &speeds)?;
    say!("written: {}", path.display());
    Ok(())
}
