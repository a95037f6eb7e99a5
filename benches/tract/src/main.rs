//! `cb-tract-peer DIR REPEATS PASSES`: for each `DIR/<model>.onnx` named in
//! `DIR/models.json` (written by `benches/onnxruntime/compare.py
//! --tract`), load it in tract, optimise it, check its outputs on
//! `DIR/<model>.input.bin` against `DIR/<model>.expected.bin` (mu, sigma,
//! bonus from cb-core), and time one forward pass at batch 1 on one thread:
//! the best over REPEATS of the mean over PASSES. Prints one JSON object.

use anyhow::{Context, Result, bail};
use std::path::PathBuf;
use std::time::Instant;
use tract_onnx::prelude::*;

fn floats(path: &PathBuf) -> Result<Vec<f32>> {
    let b = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    if b.len() % 4 != 0 {
        bail!("{}: not whole f32 values", path.display());
    }
    Ok(b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let [_, dir, repeats, passes] = args.as_slice() else {
        bail!("usage: cb-tract-peer DIR REPEATS PASSES");
    };
    let dir = PathBuf::from(dir);
    let (repeats, passes): (usize, usize) = (repeats.parse()?, passes.parse()?);
    if repeats == 0 || passes == 0 {
        bail!("REPEATS and PASSES must be at least 1");
    }
    let list: serde_json::Value = serde_json::from_slice(
        &std::fs::read(dir.join("models.json")).context("reading models.json")?,
    )?;
    let mut out = serde_json::Map::new();
    for m in list["models"]
        .as_array()
        .context("models.json: no models")?
    {
        let name = m["name"].as_str().context("a model without a name")?;
        let shape: Vec<usize> = m["shape"]
            .as_array()
            .context("no shape")?
            .iter()
            .map(|v| v.as_u64().map(|v| v as usize).context("bad shape"))
            .collect::<Result<_>>()?;
        let model = tract_onnx::onnx()
            .model_for_path(dir.join(format!("{name}.onnx")))?
            .with_input_fact(0, f32::fact(&shape).into())?
            .into_optimized()?
            .into_runnable()?;
        let input = floats(&dir.join(format!("{name}.input.bin")))?;
        let expected = floats(&dir.join(format!("{name}.expected.bin")))?;
        let x: Tensor = tract_ndarray::Array::from_shape_vec(shape.clone(), input)?.into();
        let result = model.run(tvec!(x.clone().into()))?;
        let mut got = Vec::new();
        for t in &result {
            got.extend(t.as_slice::<f32>()?.iter().copied());
        }
        if got.len() != expected.len() {
            bail!("{name}: {} outputs, expected {}", got.len(), expected.len());
        }
        let diff = got
            .iter()
            .zip(&expected)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        let mut best = f64::INFINITY;
        for _ in 0..repeats {
            let t = Instant::now();
            for _ in 0..passes {
                std::hint::black_box(model.run(tvec!(x.clone().into()))?);
            }
            best = best.min(t.elapsed().as_secs_f64() / passes as f64);
        }
        out.insert(
            name.into(),
            serde_json::json!({"seconds_per_pass": best, "max_abs_difference": diff}),
        );
    }
    println!("{}", serde_json::Value::Object(out));
    Ok(())
}
