//! `cb-train inspect`: a blob's layers as a summary table (as torchinfo or
//! Keras' `summary()` print one), with totals, or as JSON for scripts.

use cb_core::blob::{Architecture, Layer};
use cb_core::kernels::conv2d::Conv2dShape;
use serde::Serialize;

use crate::error::TrainError;

/// One row of the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// Layer or head name.
    pub name: String,
    /// Output shape (`[C, H, W]` or `[N]`).
    pub output: Vec<usize>,
    /// Weights and biases.
    pub params: usize,
    /// Multiply-accumulates per forward pass.
    pub macs: usize,
    /// Bytes of the weights and biases in the blob's precision.
    pub weight_bytes: usize,
    /// Bytes of the output activation in the blob's precision.
    pub activation_bytes: usize,
}

/// A whole blob's summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The blob file.
    pub file: String,
    /// Blob format version.
    pub version: u16,
    /// `f32` or `int8`.
    pub precision: String,
    /// Bytes of the blob file.
    pub bytes: usize,
    /// Input `[C, H, W]`.
    pub input: [usize; 3],
    /// One row per layer and head.
    pub rows: Vec<Row>,
    /// Total weights and biases (as cb-core counts them).
    pub params: usize,
    /// Total multiply-accumulates (as cb-core counts them).
    pub macs: usize,
    /// Scratch bytes one forward pass needs in cb-core.
    pub scratch_bytes: usize,
}

/// Read a blob file, load it in cb-core (f32 or int8, as its header says)
/// and summarise it: the load is the check that cb-core accepts it.
pub fn summarise(path: &std::path::Path) -> Result<Summary, TrainError> {
    let bytes = cb_blob::fileio::read_bounded(path, cb_blob::fileio::MAX_BLOB_BYTES)
        .map_err(TrainError::File)?;
    let bad_blob = |what, source| TrainError::BlobFile {
        path: path.to_path_buf(),
        what,
        source,
    };
    let decoded =
        cb_core::blob::decode(&bytes).map_err(|e| bad_blob("is not a readable blob", e))?;
    let loads = |e| bad_blob("does not load in cb-core", e);
    let (int8, params, macs, scratch_bytes) = match decoded.precision {
        cb_core::blob::Precision::F32 => {
            let m = cb_core::Model::from_bytes(&bytes).map_err(loads)?;
            (false, m.params(), m.macs(), 4 * m.scratch_len())
        }
        cb_core::blob::Precision::Int8(_) => {
            let m = cb_core::quant::QuantModel::from_bytes(&bytes).map_err(loads)?;
            (true, m.params(), m.macs(), m.scratch_len())
        }
    };
    let a = &decoded.architecture;
    Ok(Summary {
        file: path.display().to_string(),
        version: decoded.version,
        precision: if int8 { "int8" } else { "f32" }.into(),
        bytes: bytes.len(),
        input: [a.input.channels, a.input.height, a.input.width].map(usize::from),
        rows: rows(a, int8)?,
        params,
        macs,
        scratch_bytes,
    })
}

/// The rows of `arch`, with 4 bytes per weight and activation for f32 and 1
/// for `int8` (int8 biases are int32, counted as 4).
pub fn rows(arch: &Architecture, int8: bool) -> Result<Vec<Row>, TrainError> {
    let value = if int8 { 1 } else { 4 };
    let bad = || TrainError::Architecture("the shapes overflow".into());
    let i = &arch.input;
    let mut shape = vec![
        usize::from(i.channels),
        usize::from(i.height),
        usize::from(i.width),
    ];
    let mut out = Vec::new();
    for (n, layer) in arch.layers.iter().enumerate() {
        let (name, params, macs, biases) = match *layer {
            Layer::Conv2d {
                out_channels,
                kernel,
                stride,
                padding,
            } => {
                let [c, h, w] = <[usize; 3]>::try_from(shape.clone()).map_err(|_| bad())?;
                // cb-core's own geometry, so the shapes here are the ones it runs
                let conv = Conv2dShape {
                    in_c: c,
                    in_h: h,
                    in_w: w,
                    out_c: usize::from(out_channels),
                    kernel: kernel.map(usize::from),
                    stride: stride.map(usize::from),
                    padding: padding.map(usize::from),
                };
                let [oh, ow] = conv.out_hw().ok_or_else(bad)?;
                let (oc, k) = (conv.out_c, conv.patch_len().ok_or_else(bad)?);
                shape = vec![oc, oh, ow];
                (
                    format!("conv {}x{}/{}", kernel[0], kernel[1], stride[0]),
                    k * oc + oc,
                    k * oc * oh * ow,
                    oc,
                )
            }
            Layer::Dense { out: o } => {
                let inputs: usize = shape.iter().product();
                let o = o as usize;
                shape = vec![o];
                ("dense".to_string(), inputs * o + o, inputs * o, o)
            }
            Layer::Flatten => {
                shape = vec![shape.iter().product()];
                ("flatten".to_string(), 0, 0, 0)
            }
            Layer::Activation(a) => (format!("{a:?}").to_lowercase(), 0, 0, 0),
        };
        let elements: usize = shape.iter().product();
        out.push(Row {
            name: format!("{n}: {name}"),
            output: shape.clone(),
            params,
            macs,
            weight_bytes: (params - biases) * value + biases * 4,
            activation_bytes: elements * value,
        });
    }
    let features: usize = shape.iter().product();
    let h = arch.heads;
    for (name, outputs) in [
        ("mu", h.latent.map(usize::from)),
        ("sigma", h.latent.map(usize::from)),
        ("policy", h.policy_actions.map(usize::from)),
        ("value", h.value_outputs.map(usize::from)),
    ] {
        if let Some(o) = outputs {
            out.push(Row {
                name: format!("head {name}"),
                output: vec![o],
                params: features * o + o,
                macs: features * o,
                weight_bytes: features * o * value + o * 4,
                activation_bytes: o * value,
            });
        }
    }
    Ok(out)
}

/// The summary as a text table with totals.
pub fn table(s: &Summary) -> String {
    let mut t = format!(
        "{}: loads in cb-core (format version {}, {}), {} bytes; input {} x {} x {}\n",
        s.file, s.version, s.precision, s.bytes, s.input[0], s.input[1], s.input[2]
    );
    t += &format!(
        "{:<18} {:>14} {:>10} {:>12} {:>13} {:>16}\n",
        "layer", "output", "params", "MACs", "weight bytes", "activation bytes"
    );
    let shape = |v: &[usize]| {
        v.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join("x")
    };
    for r in &s.rows {
        t += &format!(
            "{:<18} {:>14} {:>10} {:>12} {:>13} {:>16}\n",
            r.name,
            shape(&r.output),
            r.params,
            r.macs,
            r.weight_bytes,
            r.activation_bytes
        );
    }
    let wb: usize = s.rows.iter().map(|r| r.weight_bytes).sum();
    t += &format!(
        "{:<18} {:>14} {:>10} {:>12} {:>13} {:>16}\n",
        "total", "", s.params, s.macs, wb, ""
    );
    t += &format!("scratch for one forward pass: {} bytes\n", s.scratch_bytes);
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rows_add_up_to_what_cb_core_counts() {
        for arch in [
            cb_blob::random::atari_compressor(),
            cb_blob::random::small_compressor(),
            cb_blob::random::tiny_compressor(),
        ] {
            let bytes = cb_blob::random::random_blob(arch.clone(), 1)
                .unwrap()
                .to_bytes()
                .unwrap();
            let m = cb_core::Model::from_bytes(&bytes).unwrap();
            let r = rows(&arch, false).unwrap();
            assert_eq!(r.iter().map(|r| r.params).sum::<usize>(), m.params());
            assert_eq!(r.iter().map(|r| r.macs).sum::<usize>(), m.macs());
        }
    }
}
