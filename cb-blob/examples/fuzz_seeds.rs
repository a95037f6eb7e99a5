//! Writes seed blobs for the fuzz targets: `cargo run -p cb-blob --example
//! fuzz_seeds -- DIR` writes `DIR/blob_bytes/*` (whole blobs) and
//! `DIR/blob_payload/*` (the same blobs without their 4-byte checksum), each
//! architecture as an f32 and as an int8 blob.

use cb_blob::random::{random_blob, tiny_compressor};
use cb_core::blob::{Activation, Layer};
use std::{fs, path::PathBuf};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = PathBuf::from(std::env::args().nth(1).ok_or("usage: fuzz_seeds DIR")?);
    let mut archs = vec![tiny_compressor()];
    // Variants that reach other layer kinds and heads.
    let mut a = tiny_compressor();
    a.heads.policy_actions = Some(5);
    a.heads.value_outputs = Some(2);
    archs.push(a);
    let mut b = tiny_compressor();
    b.layers[1] = Layer::Activation(Activation::Relu);
    b.layers[0] = Layer::Conv2d {
        out_channels: 3,
        kernel: [2, 3],
        stride: [1, 2],
        padding: [1, 0],
    };
    archs.push(b);
    for sub in ["blob_bytes", "blob_payload"] {
        fs::create_dir_all(dir.join(sub))?;
    }
    let n = archs.len();
    for (i, arch) in archs.into_iter().enumerate() {
        let blob = random_blob(arch, i as u64)?;
        // Each architecture as an f32 blob and as an int8 one.
        let len = usize::from(blob.architecture.input.height)
            * usize::from(blob.architecture.input.width)
            * usize::from(blob.architecture.input.channels);
        let calib: Vec<f32> = (0..8)
            .flat_map(|s| cb_blob::random::random_observation(len, s))
            .collect();
        let int8 = cb_blob::quantise::quantise(&blob, &calib)?.to_bytes()?;
        fs::write(dir.join("blob_bytes").join(format!("seed{}", i + n)), &int8)?;
        fs::write(
            dir.join("blob_payload").join(format!("seed{}", i + n)),
            &int8[..int8.len() - 4],
        )?;
        let bytes = blob.to_bytes()?;
        fs::write(dir.join("blob_bytes").join(format!("seed{i}")), &bytes)?;
        fs::write(
            dir.join("blob_payload").join(format!("seed{i}")),
            &bytes[..bytes.len() - 4],
        )?;
    }
    Ok(())
}
