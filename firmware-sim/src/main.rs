//! `cb-onboard`: run cb-core the way an agent's onboard loop does.

use anyhow::{Context, Result, bail};
use cb_core::Model;
use cb_core::normalise::RewardNormaliser;
use clap::{Parser, Subcommand};
use firmware_sim::camera::Camera;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser)]
#[command(version, about = "Curiosity-Bottleneck onboard novelty scoring")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Score a stream of synthetic camera frames with a compressor blob.
    ///
    /// Without --blob, a randomly initialised 1x42x42 compressor is written to
    /// OUT/demo-compressor.cbnb and used: its bonus exercises the whole path
    /// (blob -> cb-core -> reward normaliser -> telemetry) but measures no learnt
    /// novelty until a trained blob is given.
    Demo {
        /// A cb-core blob to load (1x42x42 input) instead of a random one.
        #[arg(long)]
        blob: Option<PathBuf>,
        /// Number of frames to score.
        #[arg(long, default_value_t = 2000)]
        frames: usize,
        /// Probability that a frame carries the Random Box distraction.
        #[arg(long, default_value_t = 0.2)]
        p_distract: f64,
        /// Seed of the camera and of the random blob.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Folder for the telemetry CSV (and the random blob).
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
    },
    /// Run Treasure Hunt onboard: a trained policy blob acts, a trained
    /// compressor blob scores every frame (both in cb-core), telemetry to CSV.
    /// The blobs are what `cb-train treasure-hunt` writes into each run folder.
    TreasureHunt {
        /// Policy blob (`policy.cbnb`).
        #[arg(long)]
        policy: PathBuf,
        /// Compressor blob (`compressor.cbnb` of a CB run).
        #[arg(long)]
        compressor: PathBuf,
        /// Distraction onset: none, movement or location.
        #[arg(long, default_value = "location")]
        onset: String,
        /// Steps to run.
        #[arg(long, default_value_t = 3000)]
        steps: usize,
        /// Seed of the world and the action sampling.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Folder for `telemetry.csv`.
        #[arg(long, default_value = "out/onboard-treasure-hunt")]
        out: PathBuf,
    },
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

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Demo {
            blob,
            frames,
            p_distract,
            seed,
            out,
        } => demo(blob, frames, p_distract, seed, out),
        Command::TreasureHunt {
            policy,
            compressor,
            onset,
            steps,
            seed,
            out,
        } => treasure_hunt(&policy, &compressor, &onset, steps, seed, &out),
    }
}

fn treasure_hunt(
    policy: &std::path::Path,
    compressor: &std::path::Path,
    onset: &str,
    steps: usize,
    seed: u64,
    out: &std::path::Path,
) -> Result<()> {
    use firmware_sim::treasure_hunt::{Onset, WorldConfig};
    let onset = match onset {
        "none" => Onset::None,
        "movement" => Onset::MOVEMENT,
        "location" => Onset::LOCATION,
        other => bail!("--onset must be none, movement or location, got {other:?}"),
    };
    let read =
        |p: &std::path::Path| std::fs::read(p).with_context(|| format!("reading {}", p.display()));
    let (pb, cb) = (read(policy)?, read(compressor)?);
    let policy = Model::from_bytes(&pb).context("loading the policy blob")?;
    let compressor = Model::from_bytes(&cb).context("loading the compressor blob")?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let csv_path = out.join("telemetry.csv");
    let mut csv = csv::Writer::from_path(&csv_path)?;
    csv.write_record([
        "step",
        "action",
        "reward",
        "distracted",
        "bonus",
        "normalised",
        "latency_us",
    ])?;
    let mut write_err = None;
    let cfg = WorldConfig {
        onset,
        ..WorldConfig::default()
    };
    let s = firmware_sim::onboard::run(&policy, &compressor, cfg, steps, seed, &mut |t| {
        if write_err.is_none() {
            write_err = csv
                .write_record([
                    t.step.to_string(),
                    t.action.to_string(),
                    t.reward.to_string(),
                    u8::from(t.distracted).to_string(),
                    t.bonus.to_string(),
                    t.normalised.to_string(),
                    format!("{:.1}", t.latency_us),
                ])
                .err();
        }
    })?;
    if let Some(e) = write_err {
        return Err(e.into());
    }
    csv.flush()?;
    println!(
        "steps {}: items {} ({:.1} per 1k), distracted frames {}",
        s.steps,
        s.items,
        f64::from(s.items) * 1000.0 / s.steps.max(1) as f64,
        s.distracted_frames
    );
    println!(
        "mean KL bonus: clean {:.3} nats, distracted {:.3} nats",
        s.mean_bonus_clean, s.mean_bonus_distracted
    );
    println!(
        "mean latency per step (policy + compressor + normaliser): {:.1} us",
        s.mean_latency_us
    );
    println!("telemetry: {}", csv_path.display());
    Ok(())
}

fn demo(blob: Option<PathBuf>, frames: usize, p: f64, seed: u64, out: PathBuf) -> Result<()> {
    if !(0.0..=1.0).contains(&p) {
        bail!("--p-distract must be in [0, 1], got {p}");
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let bytes = match &blob {
        Some(path) => std::fs::read(path).with_context(|| format!("reading {}", path.display()))?,
        None => {
            let bytes = cb_blob::random::random_blob(cb_blob::random::small_compressor(), seed)?
                .to_bytes()?;
            let path = out.join("demo-compressor.cbnb");
            std::fs::write(&path, &bytes)?;
            println!(
                "wrote random compressor blob {} ({} bytes)",
                path.display(),
                bytes.len()
            );
            bytes
        }
    };
    let model = Model::from_bytes(&bytes).context("loading the blob")?;
    let arch = model.architecture();
    if arch.input.channels != 1 || arch.input.height != arch.input.width {
        bail!(
            "the demo camera is square greyscale; blob input is {:?}",
            arch.input
        );
    }
    let size = usize::from(arch.input.height);
    println!(
        "model: input 1x{size}x{size}, {} params, {} MACs/frame, scratch {} KiB",
        model.params(),
        model.macs(),
        model.scratch_len() * 4 / 1024
    );
    let mut scratch = vec![0.0f32; model.scratch_len()];
    let mut camera = Camera::new(size, seed);
    let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(seed ^ 0x5eed);
    let mut normaliser = RewardNormaliser::<1>::new(0.99)?;
    let csv_path = out.join("telemetry.csv");
    let mut csv = csv::Writer::from_path(&csv_path)?;
    csv.write_record(["step", "distracted", "bonus", "reward", "latency_us"])?;
    let mut sums = [(0.0f64, 0usize); 2];
    let mut total_time = 0.0;
    for step in 0..frames {
        let distracted = rand::Rng::random_bool(&mut rng, p);
        let frame = camera.frame(distracted);
        let t = Instant::now();
        let bonus = model.posterior(&frame[..], &mut scratch)?.bonus;
        normaliser.observe(&[bonus])?;
        let reward = normaliser.normalise(bonus);
        let us = t.elapsed().as_secs_f64() * 1e6;
        total_time += us;
        let s = &mut sums[usize::from(distracted)];
        s.0 += f64::from(bonus);
        s.1 += 1;
        csv.write_record([
            step.to_string(),
            u8::from(distracted).to_string(),
            bonus.to_string(),
            reward.to_string(),
            format!("{us:.1}"),
        ])?;
    }
    csv.flush()?;
    let mean = |(s, n): (f64, usize)| if n > 0 { s / n as f64 } else { f64::NAN };
    println!("frames: {frames} ({} distracted)", sums[1].1);
    println!(
        "mean KL bonus, clean frames:      {:.4} nats",
        mean(sums[0])
    );
    println!(
        "mean KL bonus, distracted frames: {:.4} nats",
        mean(sums[1])
    );
    println!(
        "mean latency per frame (bonus + normaliser): {:.1} us",
        total_time / frames.max(1) as f64
    );
    println!("telemetry: {}", csv_path.display());
    Ok(())
}
