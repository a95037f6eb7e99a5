//! Writes seed blobs for the fuzz targets: `cargo run -p cb-blob --example
//! fuzz_seeds -- DIR` writes `DIR/blob_bytes/*` (whole blobs) and
//! `DIR/blob_payload/*` (the same blobs without their 4-byte checksum).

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
    for (i, arch) in archs.into_iter().enumerate() {
        let bytes = random_blob(arch, i as u64)?.to_bytes()?;
        fs::write(dir.join("blob_bytes").join(format!("seed{i}")), &bytes)?;
        fs::write(
            dir.join("blob_payload").join(format!("seed{i}")),
            &bytes[..bytes.len() - 4],
        )?;
    }
    Ok(())
}
