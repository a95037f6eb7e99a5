//! Load-time validation: checks a decoded blob against its own architecture and
//! turns it into a plan of steps with every size precomputed, so the forward
//! pass does no shape arithmetic that could fail.

use core::fmt::Write;

use crate::blob::{
    Activation, Architecture, Blob, F32Le, Layer, MAX_LAYERS, MAX_RANK, MAX_TENSORS, TensorRef,
};
use crate::error::{Error, Result, TensorSlot};
use crate::kernels::conv2d::Conv2dShape;

/// One precomputed step of the trunk.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Step<'a> {
    Conv {
        shape: Conv2dShape,
        weight: F32Le<'a>,
        bias: F32Le<'a>,
    },
    Dense {
        inputs: usize,
        outputs: usize,
        weight: F32Le<'a>,
        bias: F32Le<'a>,
    },
    Activation {
        act: Activation,
        len: usize,
    },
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
    pub input_len: usize,
    pub mean: F32Le<'a>,
    pub std: F32Le<'a>,
    pub steps: heapless::Vec<Step<'a>, MAX_LAYERS>,
    pub features: usize,
    pub compressor: Option<(DenseHead<'a>, DenseHead<'a>)>,
    pub policy: Option<DenseHead<'a>>,
    pub value: Option<DenseHead<'a>>,
    /// Largest activation, in f32 (two buffers of this size ping-pong).
    pub max_activation: usize,
    /// Largest packed-patch buffer of any convolution, in f32.
    pub max_col: usize,
    pub macs: usize,
    pub params: usize,
}

#[derive(Clone, Copy)]
enum Shape {
    Chw([usize; 3]),
    Flat(usize),
}

impl Shape {
    fn len(self) -> Option<usize> {
        match self {
            Shape::Chw([c, h, w]) => c.checked_mul(h)?.checked_mul(w),
            Shape::Flat(n) => Some(n),
        }
    }
}

fn mul(a: usize, b: usize) -> Result<usize> {
    a.checked_mul(b).ok_or(Error::SizeOverflow)
}

fn add(a: usize, b: usize) -> Result<usize> {
    a.checked_add(b).ok_or(Error::SizeOverflow)
}

/// Number of tensors `arch` needs.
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

/// A tensor slot an architecture needs: its name and its shape.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SlotSpec {
    /// Which tensor (its [`core::fmt::Display`] is the name in the blob).
    pub slot: TensorSlot,
    /// Its dimensions, outermost first, in burn's layout.
    pub shape: heapless::Vec<usize, MAX_RANK>,
}

/// The tensor slots `arch` needs, in blob order, with their shapes: what a
/// writer must supply. Errors as [`crate::Model::from_bytes`] would on an
/// architecture that cannot run.
pub fn tensor_slots(arch: &Architecture) -> Result<heapless::Vec<SlotSpec, MAX_TENSORS>> {
    let mut tensors = Tensors {
        source: Source::Record(heapless::Vec::new()),
        params: 0,
        count: Error::SizeOverflow,
    };
    walk(arch, &mut tensors)?;
    match tensors.source {
        Source::Record(slots) => Ok(slots),
        Source::Blob(_) => Err(Error::SizeOverflow),
    }
}

/// Where tensors come from: a blob's list (checked one by one), or nowhere
/// (the walk only records which slots it would need). The size difference is
/// deliberate: both live briefly on the stack, and boxing needs `alloc`.
#[allow(clippy::large_enum_variant)]
enum Source<'t, 'a> {
    Blob(core::slice::Iter<'t, TensorRef<'a>>),
    Record(heapless::Vec<SlotSpec, MAX_TENSORS>),
}

/// Check that `t` is slot `slot` with `shape` and `elem`-byte elements, and
/// return its bytes. Shared by the f32 and int8 loaders.
pub(crate) fn check_tensor<'a>(
    t: &TensorRef<'a>,
    slot: TensorSlot,
    shape: &[usize],
    elem: usize,
) -> Result<&'a [u8]> {
    let mut name = heapless::String::<40>::new();
    write!(name, "{slot}").map_err(|_| Error::TensorName { slot })?;
    if t.name != name.as_str() {
        return Err(Error::TensorName { slot });
    }
    if t.shape.len() != shape.len()
        || t.shape
            .iter()
            .zip(shape)
            .any(|(&a, &b)| usize::try_from(a).ok() != Some(b))
    {
        return Err(Error::TensorShape { slot });
    }
    let elements = shape.iter().try_fold(1usize, |acc, &d| mul(acc, d))?;
    let bytes = mul(elements, elem)?;
    if t.data.0.len() != bytes {
        return Err(Error::TensorLength {
            slot,
            expected: bytes,
            found: t.data.0.len(),
        });
    }
    Ok(t.data.0)
}

/// Walks the blob's tensors in slot order, checking each one.
struct Tensors<'t, 'a> {
    source: Source<'t, 'a>,
    params: usize,
    /// The error to report when the list runs out.
    count: Error,
}

impl<'a> Tensors<'_, 'a> {
    fn take(&mut self, slot: TensorSlot, shape: &[usize]) -> Result<F32Le<'a>> {
        let list = match &mut self.source {
            Source::Blob(list) => list,
            Source::Record(slots) => {
                let shape = heapless::Vec::from_slice(shape).map_err(|_| Error::SizeOverflow)?;
                slots
                    .push(SlotSpec { slot, shape })
                    .map_err(|_| Error::SizeOverflow)?;
                return Ok(F32Le::new(&[]));
            }
        };
        let t = list.next().ok_or_else(|| self.count.clone())?;
        let data = check_tensor(t, slot, shape, 4)?;
        let elements = shape.iter().try_fold(1usize, |acc, &d| mul(acc, d))?;
        let view = F32Le::new(data);
        if let Some(element) = view.iter().position(|x| !x.is_finite()) {
            return Err(Error::NonFiniteWeight { slot, element });
        }
        self.params = add(self.params, elements)?;
        Ok(view)
    }

    fn dense(
        &mut self,
        w: TensorSlot,
        b: TensorSlot,
        inputs: usize,
        outputs: usize,
    ) -> Result<DenseHead<'a>> {
        Ok(DenseHead {
            outputs,
            weight: self.take(w, &[inputs, outputs])?,
            bias: self.take(b, &[outputs])?,
        })
    }
}

fn dim(v: u16) -> usize {
    usize::from(v)
}

/// Validate `blob` and build its plan.
pub(crate) fn plan<'a>(blob: &Blob<'a>) -> Result<Plan<'a>> {
    if blob.precision != crate::blob::Precision::F32 {
        return Err(Error::WrongPrecision {
            expected: "f32",
            found: "int8",
        });
    }
    let pre = blob.preprocess;
    let positive = |x: f32| x.is_finite() && x > 0.0;
    if !positive(pre.pixel_scale) || !positive(pre.clip) {
        return Err(Error::InvalidPreprocessing);
    }
    let count = Error::TensorCount {
        expected: tensor_count(&blob.architecture),
        found: blob.tensors.len(),
    };
    let mut tensors = Tensors {
        source: Source::Blob(blob.tensors.iter()),
        params: 0,
        count: count.clone(),
    };
    // The walk reports structural errors first; a list that runs out early is
    // reported by `take`, one with tensors left over here.
    let plan = walk(&blob.architecture, &mut tensors)?;
    match tensors.source {
        Source::Blob(rest) if rest.len() == 0 => Ok(plan),
        _ => Err(count),
    }
}

/// Infer every shape of `arch`, taking each tensor from `tensors` as its slot
/// comes up.
fn walk<'a>(arch: &Architecture, tensors: &mut Tensors<'_, 'a>) -> Result<Plan<'a>> {
    let input = [
        dim(arch.input.channels),
        dim(arch.input.height),
        dim(arch.input.width),
    ];
    if input.contains(&0) {
        return Err(Error::InvalidInputShape);
    }
    let input_len = Shape::Chw(input).len().ok_or(Error::InvalidInputShape)?;
    let mean = tensors.take(TensorSlot::InputMean, &input)?;
    let std = tensors.take(TensorSlot::InputStd, &input)?;
    // Normaliser statistics are not parameters.
    tensors.params = 0;
    if let Some(element) = std.iter().position(|s| s <= 0.0) {
        return Err(Error::NonPositiveStd { element });
    }

    let mut shape = Shape::Chw(input);
    let mut steps = heapless::Vec::new();
    let mut max_activation = input_len;
    let mut max_col = 0;
    let mut macs = 0usize;
    for (i, layer) in arch.layers.iter().enumerate() {
        let index = u8::try_from(i).map_err(|_| Error::SizeOverflow)?;
        let bad = |reason| Error::InvalidLayer { index, reason };
        let step = match *layer {
            Layer::Conv2d {
                out_channels,
                kernel,
                stride,
                padding,
            } => {
                let Shape::Chw([c, h, w]) = shape else {
                    return Err(bad("a convolution needs a C x H x W input, not a flat one"));
                };
                if out_channels == 0 {
                    return Err(bad("a convolution needs at least one output channel"));
                }
                if kernel.contains(&0) || stride.contains(&0) {
                    return Err(bad("kernel and stride must be at least 1"));
                }
                let conv = Conv2dShape {
                    in_c: c,
                    in_h: h,
                    in_w: w,
                    out_c: dim(out_channels),
                    kernel: kernel.map(dim),
                    stride: stride.map(dim),
                    padding: padding.map(dim),
                };
                let [oh, ow] = conv
                    .out_hw()
                    .ok_or(bad("kernel is larger than the padded input"))?;
                max_col = max_col.max(conv.col_len().ok_or(Error::SizeOverflow)?);
                macs = add(macs, conv.macs().ok_or(Error::SizeOverflow)?)?;
                let weight = tensors.take(
                    TensorSlot::LayerWeight(index),
                    &[conv.out_c, c, conv.kernel[0], conv.kernel[1]],
                )?;
                let bias = tensors.take(TensorSlot::LayerBias(index), &[conv.out_c])?;
                shape = Shape::Chw([conv.out_c, oh, ow]);
                Step::Conv {
                    shape: conv,
                    weight,
                    bias,
                }
            }
            Layer::Dense { out } => {
                let Shape::Flat(inputs) = shape else {
                    return Err(bad(
                        "a dense layer needs a flat input: add Flatten before it",
                    ));
                };
                let outputs = usize::try_from(out).map_err(|_| Error::SizeOverflow)?;
                if outputs == 0 {
                    return Err(bad("a dense layer needs at least one output"));
                }
                macs = add(macs, mul(inputs, outputs)?)?;
                let weight = tensors.take(TensorSlot::LayerWeight(index), &[inputs, outputs])?;
                let bias = tensors.take(TensorSlot::LayerBias(index), &[outputs])?;
                shape = Shape::Flat(outputs);
                Step::Dense {
                    inputs,
                    outputs,
                    weight,
                    bias,
                }
            }
            Layer::Flatten => {
                shape = Shape::Flat(shape.len().ok_or(Error::SizeOverflow)?);
                Step::Flatten
            }
            Layer::Activation(act) => {
                if let Activation::LeakyRelu { slope } = act
                    && !slope.is_finite()
                {
                    return Err(bad("leaky ReLU slope is not finite"));
                }
                Step::Activation {
                    act,
                    len: shape.len().ok_or(Error::SizeOverflow)?,
                }
            }
        };
        max_activation = max_activation.max(shape.len().ok_or(Error::SizeOverflow)?);
        steps.push(step).map_err(|_| Error::SizeOverflow)?;
    }

    let Shape::Flat(features) = shape else {
        return Err(Error::InvalidHead {
            reason: "the trunk output is not flat: end the trunk with Flatten",
        });
    };
    let heads = arch.heads;
    if heads.latent.is_none() && heads.policy_actions.is_none() && heads.value_outputs.is_none() {
        return Err(Error::NoHeads);
    }
    let nonzero = |n: Option<u16>, reason| match n {
        Some(0) => Err(Error::InvalidHead { reason }),
        other => Ok(other.map(dim)),
    };
    let latent = nonzero(heads.latent, "the latent size is zero")?;
    let actions = nonzero(heads.policy_actions, "the policy has zero actions")?;
    let values = nonzero(heads.value_outputs, "the value head has zero outputs")?;
    let compressor = match latent {
        Some(k) => {
            macs = add(macs, mul(mul(features, k)?, 2)?)?;
            let mu = tensors.dense(TensorSlot::MuWeight, TensorSlot::MuBias, features, k)?;
            let sigma =
                tensors.dense(TensorSlot::SigmaWeight, TensorSlot::SigmaBias, features, k)?;
            Some((mu, sigma))
        }
        None => None,
    };
    let policy = match actions {
        Some(a) => {
            macs = add(macs, mul(features, a)?)?;
            Some(tensors.dense(
                TensorSlot::PolicyWeight,
                TensorSlot::PolicyBias,
                features,
                a,
            )?)
        }
        None => None,
    };
    let value = match values {
        Some(v) => {
            macs = add(macs, mul(features, v)?)?;
            Some(tensors.dense(TensorSlot::ValueWeight, TensorSlot::ValueBias, features, v)?)
        }
        None => None,
    };

    Ok(Plan {
        input_len,
        mean,
        std,
        steps,
        features,
        compressor,
        policy,
        value,
        max_activation,
        max_col,
        macs,
        params: tensors.params,
    })
}
