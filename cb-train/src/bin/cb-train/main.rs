//! `cb-train`: train, export and inspect Curiosity-Bottleneck models, and run
//! the paper's two experiments. This file is the clap layer only: each
//! subcommand's flags and body live in `commands/<name>.rs`, and the work
//! itself in the `cb_train` library.

#[macro_use]
mod output;
mod commands;

use clap::{Parser, Subcommand};

/// mimalloc instead of the system allocator: burn allocates a fresh buffer
/// for every tensor, and glibc's allocator returns the large ones to the
/// system on free, so each training step page-faulted them back in (a
/// quarter of a PPO update's time in a profile).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use commands::{
    bench, data, export, inspect, novelty, novelty_demo, novelty_probe, treasure_hunt, upgrade,
};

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
    NoveltyDemo(novelty_demo::Args),
    /// Why the bonus does or does not track rarity: the demo's setting over
    /// a grid of training settings and seeds, each run's posterior read as
    /// CB's KL, its mu and sigma parts, CB-noKL's sigma sum and the KL to a
    /// learned marginal; rank and AUROC of the rare digit per reading.
    NoveltyProbe(novelty_probe::Args),
    /// Export a checkpoint's network as a cb-core blob, f32 or int8
    /// (post-training quantisation calibrated on training images, with an
    /// accuracy report on held-out images written beside the blob).
    Export(export::Args),
    /// Benchmark one forward pass at batch 1 in burn and in cb-core, in one run,
    /// for the paper's Atari-sized compressor and the small 42x42 one.
    Bench(bench::Args),
    /// Print a blob's architecture and sizes, and check that cb-core loads it.
    Inspect(inspect::Args),
    /// Rewrite a blob of an older format version as the current one, every
    /// number kept (a version-2 int8 blob's dense weights are transposed to
    /// the `[out, in]` layout the fast int8 kernels read).
    Upgrade(upgrade::Args),
    /// The static novelty experiment of the paper's Section 5.1: Fig. 3, the
    /// Fig. 4 heat maps and Table 1 (SDR) for CB, CB-noKL, RND and SimHash,
    /// and the AUROC on never-seen classes. Finished cells are kept under
    /// --out and skipped by a rerun.
    Novelty(novelty::Args),
    /// The Treasure Hunt experiment of the paper's Section 5.2 (Fig. 5): PPO
    /// with each exploration method under both distraction onsets. Finished
    /// runs are kept under --out and skipped by a rerun.
    TreasureHunt(treasure_hunt::Args),
    /// Environment steps per second of PPO alone and PPO + each bonus,
    /// measured one after the other in this process.
    TreasureHuntBench(treasure_hunt::BenchArgs),
    /// Data-set tools.
    Data {
        #[command(subcommand)]
        command: data::Command,
    },
}

/// Errors are printed as one line with their causes (no backtrace) and exit
/// with status 1; clap reports bad flags itself with status 2.
fn main() -> std::process::ExitCode {
    let result = match Cli::parse().command {
        Command::NoveltyDemo(a) => novelty_demo::run(a),
        Command::NoveltyProbe(a) => novelty_probe::run(a),
        Command::Export(a) => export::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Inspect(a) => inspect::run(a),
        Command::Upgrade(a) => upgrade::run(a),
        Command::Novelty(a) => novelty::run(a),
        Command::TreasureHunt(a) => treasure_hunt::run(a),
        Command::TreasureHuntBench(a) => treasure_hunt::bench(a),
        Command::Data { command } => data::run(command),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
