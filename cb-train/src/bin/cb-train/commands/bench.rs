//! `cb-train bench`: one forward pass at batch 1 in burn and in cb-core.

use std::path::PathBuf;

use anyhow::Result;
use cb_train::bench::{self, PEAK_MACS_PER_S};

/// Flags of `bench`.
#[derive(clap::Args)]
pub struct Args {
    /// Alternating measurement rounds per model (the median is reported).
    #[arg(long, default_value_t = 15)]
    rounds: usize,
    /// Forward passes per round.
    #[arg(long, default_value_t = 40)]
    per_round: usize,
    /// Also write the table as CSV here.
    #[arg(long)]
    csv: Option<PathBuf>,
}

/// Measure both models and print the table (and write the CSV).
pub fn run(a: Args) -> Result<()> {
    if a.rounds == 0 || a.per_round == 0 {
        anyhow::bail!("--rounds and --per-round must be at least 1");
    }
    let peak = PEAK_MACS_PER_S;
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
        let r = bench::bench_model(name, &arch, a.rounds, a.per_round)?;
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
    if let Some(path) = a.csv {
        let mut w = cb_train::json_file::csv_buffer();
        for r in &rows {
            w.serialize(r)?;
        }
        cb_train::json_file::write_csv(&path, w)?;
    }
    Ok(())
}
