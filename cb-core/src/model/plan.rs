//! Load-time validation of an f32 blob: walks the architecture
//! ([`crate::arch_walk`]) and takes each layer's f32 tensors as the layer comes
//! up, into a plan of steps with every size precomputed, so the forward pass
//! does no shape arithmetic that could fail.

use crate::arch_walk::{Head, LayerShape, Sizes, Walk, Weight};
use crate::blob::{Activation, Blob, F32Le, MAX_LAYERS, Precision};
use crate::error::{Error, Result, TensorSlot};
use crate::kernels::conv2d::Conv2dShape;
use crate::load::{TensorList, check_preprocess};
use crate::slots::tensor_count;

/// One precomputed step of the trunk.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Step<'a> {
    /// A convolution with its weight `[out_c, in_c, kh, kw]` and bias.
    Conv {
        shape: Conv2dShape,
        weight: F32Le<'a>,
        bias: F32Le<'a>,
    },
    /// A dense layer with its weight `[inputs, outputs]` and bias.
    Dense {
        inputs: usize,
        outputs: usize,
        weight: F32Le<'a>,
        bias: F32Le<'a>,
    },
    /// An activation on the first `len` elements.
    Activation { act: Activation, len: usize },
    /// Flatten is free: activations are stored `c, h, w` row-major already.
    Flatten,
}

/// A dense head on the trunk's features.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DenseHead<'a> {
    pub outputs: usize,
    pub weight: F32Le<'a>,
    pub bias: F32Le<'a>,
}

/// Everything [`crate::Model`] needs, validated.
#[derive(Debug, Clone)]
pub(crate) struct Plan<'a> {
    pub mean: F32Le<'a>,
    pub std: F32Le<'a>,
    pub steps: heapless::Vec<Step<'a>, MAX_LAYERS>,
    pub compressor: Option<(DenseHead<'a>, DenseHead<'a>)>,
    pub policy: Option<DenseHead<'a>>,
    pub value: Option<DenseHead<'a>>,
    /// Input, feature and scratch sizes, parameters and MACs.
    pub sizes: Sizes,
}

/// The weight and bias of a layer or head of shape `w`.
fn linear<'a>(
    tensors: &mut TensorList<'_, 'a>,
    weight: TensorSlot,
    bias: TensorSlot,
    w: Weight,
) -> Result<(F32Le<'a>, F32Le<'a>)> {
    Ok((
        tensors.f32s(weight, w.shape())?,
        tensors.f32s(bias, &[w.outputs])?,
    ))
}

/// Validate `blob` and build its plan.
// Out of line on purpose: keeps the walk's locals out of the loader's frame
// (776 bytes less peak stack on the Cortex-M4 firmware).
#[inline(never)]
pub(crate) fn plan<'a>(blob: &Blob<'a>) -> Result<Plan<'a>> {
    if blob.precision != Precision::F32 {
        return Err(Error::WrongPrecision {
            expected: "f32",
            found: "int8",
        });
    }
    check_preprocess(blob.preprocess)?;
    let arch = &blob.architecture;
    // A list that runs out early is reported by the read that finds it empty,
    // one with tensors left over by `finish`.
    let mut tensors = TensorList::new(&blob.tensors, tensor_count(arch));
    let mut walk = Walk::new(&arch.input)?;
    let (mean, std) = tensors.statistics(walk.input())?;

    let mut steps = heapless::Vec::new();
    for (i, layer) in arch.layers.iter().enumerate() {
        let index = u8::try_from(i).map_err(|_| Error::SizeOverflow)?;
        let mut take = |w| {
            linear(
                &mut tensors,
                TensorSlot::LayerWeight(index),
                TensorSlot::LayerBias(index),
                w,
            )
        };
        let step = match walk.layer(index, layer)? {
            LayerShape::Conv(shape) => {
                let (weight, bias) = take(Weight::conv(&shape))?;
                Step::Conv {
                    shape,
                    weight,
                    bias,
                }
            }
            LayerShape::Dense { inputs, outputs } => {
                let (weight, bias) = take(Weight::dense(inputs, outputs))?;
                Step::Dense {
                    inputs,
                    outputs,
                    weight,
                    bias,
                }
            }
            LayerShape::Activation { act, len } => Step::Activation { act, len },
            LayerShape::Flatten => Step::Flatten,
        };
        steps.push(step).map_err(|_| Error::SizeOverflow)?;
    }

    let heads = walk.heads(&arch.heads)?;
    let mut head = |head: Head| -> Result<Option<DenseHead<'a>>> {
        match heads.weight(head) {
            Some(w) => {
                let (weight, bias) = linear(&mut tensors, head.weight_slot(), head.bias_slot(), w)?;
                Ok(Some(DenseHead {
                    outputs: w.outputs,
                    weight,
                    bias,
                }))
            }
            None => Ok(None),
        }
    };
    // Each head's MACs are counted before its tensors are read.
    let compressor = match heads.latent {
        Some(k) => {
            walk.head(heads.features, k)?;
            walk.head(heads.features, k)?;
            head(Head::Mu)?.zip(head(Head::Sigma)?)
        }
        None => None,
    };
    if let Some(a) = heads.actions {
        walk.head(heads.features, a)?;
    }
    let policy = head(Head::Policy)?;
    if let Some(v) = heads.values {
        walk.head(heads.features, v)?;
    }
    let value = head(Head::Value)?;
    tensors.finish()?;
    Ok(Plan {
        mean,
        std,
        steps,
        compressor,
        policy,
        value,
        sizes: walk.sizes(heads.features)?,
    })
}
