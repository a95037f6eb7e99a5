//! burn network <-> cb-core blob: every exported tensor in cb-core's documented
//! layout (burn's own: `Linear` `[in, out]`, `Conv2d` `[out, in, kh, kw]`).

use burn::module::Param;
use burn::nn::Linear;
use burn::prelude::*;
use cb_blob::OwnedBlob;
use cb_core::TensorSlot;
use cb_core::blob::{Layer, Preprocess};
use std::collections::HashMap;

use crate::error::TrainError;
use crate::model::CbNet;
use crate::obs_stats::ObsStats;

/// A tensor's values as f32 (an error if its element type is not f32).
pub(crate) fn values<const D: usize>(t: Tensor<D>) -> Result<Vec<f32>, TrainError> {
    t.into_data()
        .try_into_vec::<f32>()
        .map_err(|_| TrainError::Internal("parameter is not f32"))
}

/// A dense layer's weight and bias values.
type WeightBias = (Vec<f32>, Vec<f32>);

fn linear_values(l: &Option<Linear>) -> Result<Option<WeightBias>, TrainError> {
    match l {
        Some(l) => {
            let w = values(l.weight.val())?;
            let b = match &l.bias {
                Some(b) => values(b.val())?,
                None => return Err(TrainError::Internal("linear layer without bias")),
            };
            Ok(Some((w, b)))
        }
        None => Ok(None),
    }
}

/// Which conv or dense module trunk layer `i` is.
#[derive(Clone, Copy)]
enum Param2 {
    Conv(usize),
    Dense(usize),
}

fn layer_params(net: &CbNet) -> Vec<Option<Param2>> {
    let (mut c, mut d) = (0, 0);
    net.arch
        .layers
        .iter()
        .map(|l| match l {
            Layer::Conv2d { .. } => {
                c += 1;
                Some(Param2::Conv(c - 1))
            }
            Layer::Dense { .. } => {
                d += 1;
                Some(Param2::Dense(d - 1))
            }
            _ => None,
        })
        .collect()
}

/// Export `net` with observation statistics `stats` as a cb-core blob. The
/// slots and lengths are checked here; [`OwnedBlob::to_bytes`] runs cb-core's
/// full validation when the blob is written, so it is not encoded twice.
pub fn to_blob(
    net: &CbNet,
    stats: &ObsStats,
    preprocess: Preprocess,
) -> Result<OwnedBlob, TrainError> {
    let mut tensors: HashMap<TensorSlot, Vec<f32>> = HashMap::new();
    tensors.insert(TensorSlot::InputMean, stats.mean_f32());
    tensors.insert(TensorSlot::InputStd, stats.std_f32());
    for (i, p) in layer_params(net).into_iter().enumerate() {
        let index = u8::try_from(i).map_err(|_| TrainError::Internal("layer index"))?;
        let (w, b) = match p {
            Some(Param2::Conv(c)) => {
                let conv = &net.convs[c];
                let b = conv
                    .bias
                    .as_ref()
                    .ok_or(TrainError::Internal("conv without bias"))?;
                (values(conv.weight.val())?, values(b.val())?)
            }
            Some(Param2::Dense(d)) => linear_values(&Some(net.denses[d].clone()))?
                .ok_or(TrainError::Internal("dense layer"))?,
            None => continue,
        };
        tensors.insert(TensorSlot::LayerWeight(index), w);
        tensors.insert(TensorSlot::LayerBias(index), b);
    }
    for (head, (ws, bs)) in [
        (&net.mu, (TensorSlot::MuWeight, TensorSlot::MuBias)),
        (&net.sigma, (TensorSlot::SigmaWeight, TensorSlot::SigmaBias)),
        (
            &net.policy,
            (TensorSlot::PolicyWeight, TensorSlot::PolicyBias),
        ),
        (&net.value, (TensorSlot::ValueWeight, TensorSlot::ValueBias)),
    ] {
        if let Some((w, b)) = linear_values(head)? {
            tensors.insert(ws, w);
            tensors.insert(bs, b);
        }
    }
    let blob = OwnedBlob::build(net.arch.clone(), preprocess, |spec| {
        tensors.remove(&spec.slot).unwrap_or_default()
    })?;
    Ok(blob)
}

fn tensor<const D: usize>(
    blob: &OwnedBlob,
    slot: TensorSlot,
    device: &Device,
) -> Result<Tensor<D>, TrainError> {
    let name = slot.to_string();
    let t = blob.tensor(&name).ok_or(TrainError::Internal(
        "blob lacks a tensor its architecture needs",
    ))?;
    let shape: [usize; D] = t
        .shape
        .clone()
        .try_into()
        .map_err(|_| TrainError::Internal("tensor rank"))?;
    Ok(Tensor::from_data(
        TensorData::new(t.data.clone(), shape),
        device,
    ))
}

fn set_linear(
    l: &mut Option<Linear>,
    blob: &OwnedBlob,
    w: TensorSlot,
    b: TensorSlot,
    device: &Device,
) -> Result<(), TrainError> {
    if let Some(l) = l {
        l.weight = Param::from_tensor(tensor::<2>(blob, w, device)?);
        l.bias = Some(Param::from_tensor(tensor::<1>(blob, b, device)?));
    }
    Ok(())
}

/// Rebuild a network and its observation statistics from a blob (the decoder,
/// which blobs do not carry, is freshly initialised when `decoder_out` is given).
pub fn from_blob(
    blob: &OwnedBlob,
    decoder_out: Option<usize>,
    device: &Device,
) -> Result<(CbNet, ObsStats), TrainError> {
    blob.to_bytes()?; // validates
    let mut net = CbNet::new(&blob.architecture, decoder_out, device)?;
    for (i, p) in layer_params(&net).into_iter().enumerate() {
        let index = u8::try_from(i).map_err(|_| TrainError::Internal("layer index"))?;
        let (w, b) = (TensorSlot::LayerWeight(index), TensorSlot::LayerBias(index));
        match p {
            Some(Param2::Conv(c)) => {
                net.convs[c].weight = Param::from_tensor(tensor::<4>(blob, w, device)?);
                net.convs[c].bias = Some(Param::from_tensor(tensor::<1>(blob, b, device)?));
            }
            Some(Param2::Dense(d)) => {
                let mut l = Some(net.denses[d].clone());
                set_linear(&mut l, blob, w, b, device)?;
                net.denses[d] = l.ok_or(TrainError::Internal("dense"))?;
            }
            None => {}
        }
    }
    set_linear(
        &mut net.mu,
        blob,
        TensorSlot::MuWeight,
        TensorSlot::MuBias,
        device,
    )?;
    set_linear(
        &mut net.sigma,
        blob,
        TensorSlot::SigmaWeight,
        TensorSlot::SigmaBias,
        device,
    )?;
    set_linear(
        &mut net.policy,
        blob,
        TensorSlot::PolicyWeight,
        TensorSlot::PolicyBias,
        device,
    )?;
    set_linear(
        &mut net.value,
        blob,
        TensorSlot::ValueWeight,
        TensorSlot::ValueBias,
        device,
    )?;
    let get = |name: &str| {
        blob.tensor(name)
            .map(|t| t.data.clone())
            .unwrap_or_default()
    };
    let mean: Vec<f64> = get("input.mean").into_iter().map(f64::from).collect();
    let var: Vec<f64> = get("input.std")
        .into_iter()
        .map(|s| f64::from(s).powi(2))
        .collect();
    let stats = ObsStats {
        mean,
        var,
        count: 1.0,
    };
    Ok((net, stats))
}
