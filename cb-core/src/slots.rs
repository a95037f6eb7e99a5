//! Which tensors an architecture needs, in blob order: what a blob writer
//! must supply, and how many tensors a loader expects.

use crate::arch_walk::{self, Head};
use crate::blob::{Architecture, Layer, MAX_RANK, MAX_TENSORS};
use crate::error::{Error, Result, TensorSlot};

/// A tensor slot an architecture needs: its name and its shape.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SlotSpec {
    /// Which tensor (its [`core::fmt::Display`] is the name in the blob).
    pub slot: TensorSlot,
    /// Its dimensions, outermost first, in burn's layout (an f32 blob's;
    /// an int8 blob from format version 3 stores dense weights `[out, in]`).
    pub shape: heapless::Vec<usize, MAX_RANK>,
}

/// Number of f32 tensors `arch` needs (an int8 blob adds a multiplier and a
/// shift to every weight and bias pair).
pub(crate) fn tensor_count(arch: &Architecture) -> usize {
    let layers = arch
        .layers
        .iter()
        .filter(|l| matches!(l, Layer::Conv2d { .. } | Layer::Dense { .. }))
        .count();
    let heads = usize::from(arch.heads.latent.is_some()) * 2
        + usize::from(arch.heads.policy_actions.is_some())
        + usize::from(arch.heads.value_outputs.is_some());
    2 + 2 * layers + 2 * heads
}

/// The tensor slots `arch` needs, in blob order, with their shapes: what a
/// writer of an f32 blob must supply. Errors as [`crate::Model::from_bytes`] would on an
/// architecture that cannot run.
pub fn tensor_slots(arch: &Architecture) -> Result<heapless::Vec<SlotSpec, MAX_TENSORS>> {
    let walked = arch_walk::walk(arch)?;
    let mut slots = heapless::Vec::new();
    let mut push = |slot, shape: &[usize]| -> Result<()> {
        let shape = heapless::Vec::from_slice(shape).map_err(|_| Error::SizeOverflow)?;
        slots
            .push(SlotSpec { slot, shape })
            .map_err(|_| Error::SizeOverflow)
    };
    push(TensorSlot::InputMean, &walked.input)?;
    push(TensorSlot::InputStd, &walked.input)?;
    for (i, layer) in walked.layers.iter().enumerate() {
        if let Some(weight) = layer.weight() {
            let index = u8::try_from(i).map_err(|_| Error::SizeOverflow)?;
            push(TensorSlot::LayerWeight(index), weight.shape())?;
            push(TensorSlot::LayerBias(index), &[weight.outputs])?;
        }
    }
    for head in Head::ALL {
        if let Some(weight) = walked.heads.weight(head) {
            push(head.weight_slot(), weight.shape())?;
            push(head.bias_slot(), &[weight.outputs])?;
        }
    }
    Ok(slots)
}
