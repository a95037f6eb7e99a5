//! The two benchmark compressors (the paper's Atari one and the small
//! onboard one, seeded random weights) written out for a peer runtime, and
//! cb-core's own f32 forward-pass time on them at batch 1.
//!
//! `cargo run --release -p cb-core --example peer_export -- OUT_DIR
//! [--repeats R] [--passes P]` writes, per model, `OUT_DIR/<model>.bin` (every
//! tensor, f32 little-endian, in slot order), and `OUT_DIR/peer.json`: each
//! model's architecture, preprocessing, tensor table (name, shape, offset in
//! floats), a test observation, cb-core's posterior on it (mu, sigma, bonus)
//! and its time per forward pass at every kernel level this machine runs:
//! the best over `R` repeats (default 5) of the mean over `P` passes (default
//! 300). `benches/onnxruntime/compare.py` builds the same networks in ONNX
//! Runtime from these files, checks its outputs against cb-core's, and times
//! it the same way.

use std::path::PathBuf;
use std::time::Instant;

use cb_blob::random::{atari_compressor, random_blob, random_observation, small_compressor};
use cb_core::Model;

type Error = Box<dyn std::error::Error>;

struct Args {
    out: PathBuf,
    repeats: usize,
    passes: usize,
}

fn args() -> Result<Args, Error> {
    let usage = "usage: peer_export OUT_DIR [--repeats R] [--passes P]";
    let mut out = None;
    let (mut repeats, mut passes) = (5usize, 300usize);
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--repeats" | "--passes" => {
                let v: usize = it
                    .next()
                    .ok_or(format!("{a} needs a value; {usage}"))?
                    .parse()
                    .map_err(|e| format!("{a}: {e}; {usage}"))?;
                if v == 0 {
                    return Err(format!("{a} must be at least 1").into());
                }
                if a == "--repeats" {
                    repeats = v;
                } else {
                    passes = v;
                }
            }
            "-h" | "--help" => {
                println!("{usage}");
                std::process::exit(0);
            }
            _ if a.starts_with('-') => return Err(format!("unknown flag {a}; {usage}").into()),
            _ => out = Some(PathBuf::from(a)),
        }
    }
    Ok(Args {
        out: out.ok_or(usage)?,
        repeats,
        passes,
    })
}

/// Seconds per forward pass: the best over `repeats` of the mean over
/// `passes`.
fn time(model: &Model<'_>, obs: &[f32], scratch: &mut [f32], a: &Args) -> Result<f64, Error> {
    let mut best = f64::INFINITY;
    for _ in 0..a.repeats {
        let t = Instant::now();
        for _ in 0..a.passes {
            std::hint::black_box(model.posterior(std::hint::black_box(obs), scratch)?.bonus);
        }
        best = best.min(t.elapsed().as_secs_f64() / a.passes as f64);
    }
    Ok(best)
}

fn main() -> Result<(), Error> {
    let a = args()?;
    std::fs::create_dir_all(&a.out)?;
    let mut models = Vec::new();
    for (name, arch) in [
        ("atari_84x84", atari_compressor()),
        ("small_42x42", small_compressor()),
    ] {
        let blob = random_blob(arch, 1)?;
        let bytes = blob.to_bytes()?;
        let model = Model::from_bytes(&bytes)?;
        let obs = random_observation(model.input_len(), 2);
        let mut scratch = vec![0.0f32; model.scratch_len()];
        let mut weights = Vec::new();
        let mut table = Vec::new();
        for t in &blob.tensors {
            table.push(serde_json::json!({
                "name": t.name, "shape": t.shape, "offset": weights.len() / 4,
            }));
            for v in &t.data {
                weights.extend_from_slice(&v.to_le_bytes());
            }
        }
        let file = a.out.join(format!("{name}.bin"));
        cb_blob::fileio::write_atomic(&file, &weights)?;
        let p = model.posterior(&obs[..], &mut scratch)?;
        let (mu, sigma, bonus) = (p.mu.to_vec(), p.sigma.to_vec(), p.bonus);
        let mut seconds = serde_json::Map::new();
        for level in cb_core::simd::supported() {
            cb_core::simd::cap(Some(level));
            let s = time(&model, &obs, &mut scratch, &a)?;
            seconds.insert(level.name().into(), s.into());
        }
        cb_core::simd::cap(None);
        models.push(serde_json::json!({
            "name": name,
            "weights": file.file_name().map(|f| f.to_string_lossy().into_owned()),
            "architecture": blob.architecture,
            "preprocess": blob.preprocess,
            "tensors": table,
            "macs": model.macs(),
            "params": model.params(),
            "observation": obs,
            "cb_core": {"mu": mu, "sigma": sigma, "bonus": bonus, "seconds_per_pass": seconds},
        }));
    }
    let doc = serde_json::json!({
        "repeats": a.repeats,
        "passes": a.passes,
        "models": models,
    });
    cb_blob::fileio::write_atomic(
        &a.out.join("peer.json"),
        serde_json::to_string(&doc)?.as_bytes(),
    )?;
    println!("wrote {}", a.out.join("peer.json").display());
    Ok(())
}
