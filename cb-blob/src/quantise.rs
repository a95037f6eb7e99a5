//! Post-training int8 quantisation of an f32 blob, as TensorFlow Lite does it
//! by default: activation ranges from the min and max seen on calibration
//! observations (widened to include 0), asymmetric int8 activations, symmetric
//! per-channel int8 weights, int32 biases, and TFLM's fixed-point rescales.
//!
//! Calibration runs cb-core's own f32 forward pass
//! ([`cb_core::Model::infer_traced`]), so the ranges are those of the exact
//! arithmetic the f32 blob is served with.

use std::collections::HashMap;

use cb_core::blob::{
    self, ActQuant, Activation, Architecture, Blob, Bytes, FORMAT_VERSION, HeadsQuant, Layer,
    LayerQuant, MAGIC, MAX_RANK, Precision, Preprocess, QParams, QuantSpec, Requant, TensorRef,
};
use cb_core::quant::fixed::quantize_multiplier;
use cb_core::{Owner, Stage, TensorSlot};

use crate::owned::{BlobError, OwnedBlob};

/// A tensor with raw little-endian element bytes (f32, int8 or int32).
#[derive(Debug, Clone, PartialEq)]
pub struct RawTensor {
    /// The slot name.
    pub name: String,
    /// Dimensions, outermost first.
    pub shape: Vec<usize>,
    /// Element bytes.
    pub bytes: Vec<u8>,
}

/// An int8 model with owned storage.
#[derive(Debug, Clone, PartialEq)]
pub struct QuantBlob {
    /// The network's shape.
    pub architecture: Architecture,
    /// Observation preprocessing.
    pub preprocess: Preprocess,
    /// Activation quantisation.
    pub spec: QuantSpec,
    /// Tensors in int8 slot order (see [`cb_core::blob`]).
    pub tensors: Vec<RawTensor>,
}

fn err(reason: &'static str) -> BlobError {
    BlobError::Tensor {
        index: 0,
        name: "quantisation".into(),
        reason,
    }
}

impl QuantBlob {
    /// Encode as a blob without validating it.
    pub fn to_bytes_unchecked(&self) -> Result<Vec<u8>, BlobError> {
        let mut tensors = heapless::Vec::new();
        for (index, t) in self.tensors.iter().enumerate() {
            let dims: Vec<u32> = t
                .shape
                .iter()
                .map(|&d| u32::try_from(d))
                .collect::<Result<_, _>>()
                .map_err(|_| err("dimension over u32"))?;
            let shape = heapless::Vec::<u32, MAX_RANK>::from_slice(&dims)
                .map_err(|_| err("more than 4 dimensions"))?;
            tensors
                .push(TensorRef {
                    name: &t.name,
                    shape,
                    data: Bytes(&t.bytes),
                })
                .map_err(|_| BlobError::Tensor {
                    index,
                    name: t.name.clone(),
                    reason: "more tensors than a blob can hold",
                })?;
        }
        let blob = Blob {
            magic: MAGIC,
            version: FORMAT_VERSION,
            architecture: self.architecture.clone(),
            preprocess: self.preprocess,
            precision: Precision::Int8(self.spec.clone()),
            tensors,
        };
        let mut buf = vec![0u8; blob::encoded_len(&blob)?];
        let n = blob::encode_into(&blob, &mut buf)?;
        buf.truncate(n);
        Ok(buf)
    }

    /// Encode, then check that cb-core's int8 loader accepts it.
    pub fn to_bytes(&self) -> Result<Vec<u8>, BlobError> {
        let bytes = self.to_bytes_unchecked()?;
        cb_core::quant::QuantModel::from_bytes(&bytes)?;
        Ok(bytes)
    }

    /// The tensor named `name`, mutably (for tests that corrupt blobs).
    pub fn tensor_mut(&mut self, name: &str) -> Option<&mut RawTensor> {
        self.tensors.iter_mut().find(|t| t.name == name)
    }
}

/// Min and max of every traced tensor over the calibration set.
#[derive(Debug, Clone, Default)]
pub struct Ranges {
    ranges: HashMap<Stage, (f32, f32)>,
    /// Observations seen.
    pub count: usize,
}

impl Ranges {
    /// Run `model` on each observation (`input_len` f32 each, on the trainer's
    /// scale) and record the ranges.
    pub fn calibrate(model: &cb_core::Model<'_>, observations: &[f32]) -> Result<Self, BlobError> {
        let len = model.input_len();
        if len == 0 || observations.is_empty() || !observations.len().is_multiple_of(len) {
            return Err(err(
                "calibration data is not a whole number of observations",
            ));
        }
        let mut scratch = vec![0.0f32; model.scratch_len()];
        let mut r = Ranges::default();
        for obs in observations.chunks_exact(len) {
            let ranges = &mut r.ranges;
            model.infer_traced(obs, &mut scratch, &mut |stage, values| {
                let e = ranges
                    .entry(stage)
                    .or_insert((f32::INFINITY, f32::NEG_INFINITY));
                for &v in values {
                    e.0 = e.0.min(v);
                    e.1 = e.1.max(v);
                }
            })?;
            r.count += 1;
        }
        Ok(r)
    }

    fn params(&self, key: Stage) -> Result<QParams, BlobError> {
        let &(lo, hi) = self
            .ranges
            .get(&key)
            .ok_or(err("a tensor was never seen in calibration"))?;
        Ok(qparams_for(lo, hi))
    }
}

/// Asymmetric int8 parameters covering `[lo, hi]` and 0.
pub fn qparams_for(lo: f32, hi: f32) -> QParams {
    let lo = f64::from(lo.min(0.0));
    let mut hi = f64::from(hi.max(0.0));
    if hi - lo < 1e-8 {
        hi = lo + 1e-8;
    }
    let scale = (hi - lo) / 255.0;
    let zp = (-128.0 - lo / scale).round().clamp(-128.0, 127.0) as i32;
    QParams {
        scale: scale as f32,
        zero_point: zp,
    }
}

fn requant(m: f64) -> Result<Requant, BlobError> {
    quantize_multiplier(m).ok_or(err("a rescale is out of TFLM's range"))
}

fn i32_bytes(v: impl IntoIterator<Item = i32>) -> Vec<u8> {
    v.into_iter().flat_map(i32::to_le_bytes).collect()
}

/// Quantise one weight/bias pair. `channels_first`: the weight's first
/// dimension is the output channel (conv `[out, in, kh, kw]`); otherwise the
/// last (dense `[in, out]`). The int8 weight is written output channel first
/// either way: a dense weight becomes `[out, in]`, the layout of int8 blobs
/// from format version 3 (`cb_core::blob::INT8_OUT_IN_VERSION`).
fn linear(
    out: &mut Vec<RawTensor>,
    blob: &OwnedBlob,
    w_slot: TensorSlot,
    b_slot: TensorSlot,
    owner: Owner,
    s_in: f32,
    s_out: f32,
) -> Result<(), BlobError> {
    let w = blob
        .tensor(&w_slot.to_string())
        .ok_or(err("a weight tensor is missing"))?;
    let b = blob
        .tensor(&b_slot.to_string())
        .ok_or(err("a bias tensor is missing"))?;
    let channels = b.data.len();
    let channels_first = w.shape.len() == 4;
    let per = w.data.len() / channels.max(1);
    let index = |c: usize, k: usize| {
        if channels_first {
            c * per + k
        } else {
            k * channels + c
        }
    };
    let mut q = vec![0u8; w.data.len()];
    let mut bias = Vec::with_capacity(channels);
    let mut mult = Vec::with_capacity(channels);
    let mut shift = Vec::with_capacity(channels);
    for c in 0..channels {
        let max = (0..per)
            .map(|k| w.data[index(c, k)].abs())
            .fold(0.0f32, f32::max);
        let s_w = if max > 0.0 {
            f64::from(max) / 127.0
        } else {
            1.0
        };
        for k in 0..per {
            let v = (f64::from(w.data[index(c, k)]) / s_w)
                .round()
                .clamp(-127.0, 127.0) as i8;
            q[c * per + k] = v as u8;
        }
        let s_b = f64::from(s_in) * s_w;
        bias.push(
            (f64::from(b.data[c]) / s_b)
                .round()
                .clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32,
        );
        let r = requant(s_b / f64::from(s_out))?;
        mult.push(r.multiplier);
        shift.push(r.shift);
    }
    let shape = match w.shape[..] {
        [inputs, outputs] => vec![outputs, inputs],
        _ => w.shape.clone(),
    };
    out.push(RawTensor {
        name: w.name.clone(),
        shape,
        bytes: q,
    });
    out.push(RawTensor {
        name: b.name.clone(),
        shape: b.shape.clone(),
        bytes: i32_bytes(bias),
    });
    for (slot, v) in [
        (TensorSlot::Multiplier(owner), mult),
        (TensorSlot::Shift(owner), shift),
    ] {
        out.push(RawTensor {
            name: slot.to_string(),
            shape: vec![channels],
            bytes: i32_bytes(v),
        });
    }
    Ok(())
}

/// Quantise `blob` with activation ranges measured on `calibration`
/// (observations on the trainer's scale, `input_len` f32 each).
pub fn quantise(blob: &OwnedBlob, calibration: &[f32]) -> Result<QuantBlob, BlobError> {
    let bytes = blob.to_bytes()?;
    let model = cb_core::Model::from_bytes(&bytes)?;
    let ranges = Ranges::calibrate(&model, calibration)?;
    let arch = &blob.architecture;
    let mut tensors = Vec::new();
    for name in ["input.mean", "input.std"] {
        let t = blob
            .tensor(name)
            .ok_or(err("a normaliser tensor is missing"))?;
        tensors.push(RawTensor {
            name: t.name.clone(),
            shape: t.shape.clone(),
            bytes: t.data.iter().flat_map(|x| x.to_le_bytes()).collect(),
        });
    }
    let input = ranges.params(Stage::Input)?;
    let mut cur = input;
    let mut layers = heapless::Vec::new();
    for (i, layer) in arch.layers.iter().enumerate() {
        let index = u8::try_from(i).map_err(|_| err("layer index"))?;
        let lq = match *layer {
            Layer::Conv2d { .. } | Layer::Dense { .. } => {
                let output = ranges.params(Stage::Layer(i))?;
                linear(
                    &mut tensors,
                    blob,
                    TensorSlot::LayerWeight(index),
                    TensorSlot::LayerBias(index),
                    Owner::Layer(index),
                    cur.scale,
                    output.scale,
                )?;
                LayerQuant {
                    output,
                    act: ActQuant::None,
                }
            }
            Layer::Activation(Activation::LeakyRelu { slope }) => {
                if !(0.0..1.0).contains(&slope) {
                    return Err(err("int8 leaky ReLU needs a slope in [0, 1)"));
                }
                let output = ranges.params(Stage::Layer(i))?;
                let ratio = f64::from(cur.scale) / f64::from(output.scale);
                LayerQuant {
                    output,
                    act: ActQuant::LeakyRelu {
                        identity: requant(ratio)?,
                        alpha: requant(f64::from(slope) * ratio)?,
                    },
                }
            }
            Layer::Flatten | Layer::Activation(_) => LayerQuant {
                output: cur,
                act: ActQuant::None,
            },
        };
        cur = lq.output;
        layers.push(lq).map_err(|_| err("too many layers"))?;
    }
    let mut head = |key, present: bool, w, b, owner| -> Result<Option<QParams>, BlobError> {
        if !present {
            return Ok(None);
        }
        let q = ranges.params(key)?;
        linear(&mut tensors, blob, w, b, owner, cur.scale, q.scale)?;
        Ok(Some(q))
    };
    let h = arch.heads;
    let mu = head(
        Stage::Mu,
        h.latent.is_some(),
        TensorSlot::MuWeight,
        TensorSlot::MuBias,
        Owner::Mu,
    )?;
    let sigma = head(
        Stage::SigmaPre,
        h.latent.is_some(),
        TensorSlot::SigmaWeight,
        TensorSlot::SigmaBias,
        Owner::Sigma,
    )?;
    let policy = head(
        Stage::Policy,
        h.policy_actions.is_some(),
        TensorSlot::PolicyWeight,
        TensorSlot::PolicyBias,
        Owner::Policy,
    )?;
    let value = head(
        Stage::Value,
        h.value_outputs.is_some(),
        TensorSlot::ValueWeight,
        TensorSlot::ValueBias,
        Owner::Value,
    )?;
    Ok(QuantBlob {
        architecture: arch.clone(),
        preprocess: blob.preprocess,
        spec: QuantSpec {
            input,
            layers,
            heads: HeadsQuant {
                mu,
                sigma,
                policy,
                value,
            },
        },
        tensors,
    })
}
