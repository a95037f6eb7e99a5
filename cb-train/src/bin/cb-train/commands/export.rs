//! `cb-train export`: a checkpoint's network as an f32 or int8 cb-core blob.

use std::path::PathBuf;

use anyhow::Result;
use burn::prelude::*;
use cb_core::blob::Preprocess;
use cb_train::{checkpoint, export, json_file, quant_export};

/// Flags of `export`.
#[derive(clap::Args)]
pub struct Args {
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
}

/// The blob's number format.
#[derive(clap::ValueEnum, Clone, Copy, PartialEq, Eq)]
enum Precision {
    /// 32-bit float weights and arithmetic.
    F32,
    /// int8 weights and activations, TFLM arithmetic.
    Int8,
}

const NEEDS_CALIBRATION: &str =
    "--precision int8 needs --calibration <IDX folder> (e.g. data/mnist)";

/// Load, convert, write the blob (and the int8 report), then print.
pub fn run(a: Args) -> Result<()> {
    let calibration = match (a.precision, a.calibration) {
        (Precision::Int8, None) => anyhow::bail!(NEEDS_CALIBRATION),
        (Precision::Int8, Some(dir)) => Some(dir),
        (Precision::F32, _) => None,
    };
    let device = Device::flex();
    let (net, _, meta) = checkpoint::load(
        &a.checkpoint,
        burn::optim::AdamConfig::new().init(),
        &device,
    )?;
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
    let (bytes, report) = match calibration {
        None => (blob.to_bytes()?, None),
        Some(data) => {
            let (bytes, r) = quant_export::quantise_and_report(
                &blob,
                &data,
                a.calibration_count,
                a.heldout_count,
            )?;
            (bytes, Some(r))
        }
    };
    json_file::write_file(&a.out, &bytes)?;
    if let Some(r) = report {
        let path = a.out.with_extension("report.json");
        json_file::write_json(&path, &r)?;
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
    say!("wrote {} ({} bytes)", a.out.display(), bytes.len());
    Ok(())
}
