//! Load-time validation of an int8 blob: the architecture walked first
//! ([`crate::arch_walk`]), then every tensor's name, shape and byte length and
//! every quantisation parameter's range, into the steps the forward pass runs.

use super::linear::{DenseLayout, I32Le, QLinear};
use crate::arch_walk::{self, Head, LayerShape, Sizes, Weight};
use crate::blob::{
    ActQuant, Activation, Blob, F32Le, FORMAT_VERSION, INT8_OUT_IN_VERSION, MAX_LAYERS,
    OLDEST_FORMAT_VERSION, Precision, QParams, QuantSpec, Requant,
};
use crate::error::{Error, Owner, Result, TensorSlot};
use crate::kernels::conv2d::Conv2dShape;
use crate::load::{TensorList, check_preprocess};
use crate::slots::tensor_count;

/// One precomputed step of the int8 trunk.
#[derive(Debug, Clone, Copy)]
pub(crate) enum QStep<'a> {
    /// A convolution and its int8 arithmetic.
    Conv {
        shape: Conv2dShape,
        lin: QLinear<'a>,
    },
    /// A dense layer and its int8 arithmetic.
    Dense {
        inputs: usize,
        outputs: usize,
        lin: QLinear<'a>,
    },
    /// ReLU on the first `len` elements: clamp at the zero point.
    Relu { len: usize, zp: i32 },
    /// TFLM's leaky ReLU on the first `len` elements.
    Leaky {
        len: usize,
        in_zp: i32,
        out_zp: i32,
        identity: Requant,
        alpha: Requant,
    },
    /// Flatten and Identity: nothing to do.
    Nothing,
}

/// A dense head on the trunk's features with its output quantisation.
#[derive(Debug, Clone, Copy)]
pub(crate) struct QHead<'a> {
    pub outputs: usize,
    pub lin: QLinear<'a>,
    pub out: QParams,
}

/// Everything [`crate::quant::QuantModel`] needs, validated.
#[derive(Debug, Clone)]
pub(crate) struct QPlan<'a> {
    pub mean: F32Le<'a>,
    pub std: F32Le<'a>,
    pub input: QParams,
    pub steps: heapless::Vec<QStep<'a>, MAX_LAYERS>,
    pub mu: Option<QHead<'a>>,
    pub sigma: Option<QHead<'a>>,
    pub policy: Option<QHead<'a>>,
    pub value: Option<QHead<'a>>,
    /// The layout of every dense layer's and head's weights.
    pub dense: DenseLayout,
    /// Input, feature and scratch sizes, parameters and MACs.
    pub sizes: Sizes,
}

fn i32s<'a>(r: &mut TensorList<'_, 'a>, slot: TensorSlot, shape: &[usize]) -> Result<I32Le<'a>> {
    Ok(I32Le::new(r.next(slot, shape, 4)?))
}

/// Weight, bias, multiplier and shift of one layer or head.
fn linear<'a>(
    r: &mut TensorList<'_, 'a>,
    [w, b]: [TensorSlot; 2],
    owner: Owner,
    weight: Weight,
    [in_zp, out_zp]: [i32; 2],
) -> Result<QLinear<'a>> {
    let outputs = [weight.outputs];
    let weight = r.next(w, weight.shape(), 1)?;
    if weight.iter().any(|&b| b as i8 == i8::MIN) {
        return Err(Error::InvalidQuantisation {
            reason: "an int8 weight is -128 (weights are symmetric in [-127, 127])",
        });
    }
    let bias = i32s(r, b, &outputs)?;
    let multiplier = i32s(r, TensorSlot::Multiplier(owner), &outputs)?;
    let shift = i32s(r, TensorSlot::Shift(owner), &outputs)?;
    check_requant(multiplier, shift)?;
    Ok(QLinear {
        weight,
        bias,
        multiplier,
        shift,
        in_zp,
        out_zp,
    })
}

fn requant_ok(r: Requant) -> bool {
    (r.multiplier == 0 || (1 << 30..=i32::MAX).contains(&r.multiplier))
        && (-31..=30).contains(&r.shift)
}

fn check_requant(m: I32Le<'_>, s: I32Le<'_>) -> Result<()> {
    for (multiplier, shift) in m.iter().zip(s.iter()) {
        if !requant_ok(Requant { multiplier, shift }) {
            return Err(Error::InvalidQuantisation {
                reason: "a requantisation multiplier or shift is out of range",
            });
        }
    }
    Ok(())
}

fn qparams(p: QParams) -> Result<QParams> {
    if p.is_valid() {
        Ok(p)
    } else {
        Err(Error::InvalidQuantisation {
            reason: "a scale is not positive and finite or a zero point is not an int8",
        })
    }
}

/// Validate an int8 blob and build its plan.
// Out of line on purpose: keeps the walk's locals out of the loader's frame
// (776 bytes less peak stack on the Cortex-M4 firmware).
#[inline(never)]
pub(crate) fn plan<'a>(blob: &Blob<'a>) -> Result<QPlan<'a>> {
    let spec: &QuantSpec = match &blob.precision {
        Precision::Int8(spec) => spec,
        Precision::F32 => {
            return Err(Error::WrongPrecision {
                expected: "int8",
                found: "f32",
            });
        }
    };
    check_preprocess(blob.preprocess)?;
    let arch = &blob.architecture;
    // The whole architecture is walked first, so every structural error comes
    // before any tensor or quantisation error.
    let walked = arch_walk::walk(arch)?;
    // The version decides the dense layout; a blob built in memory (not
    // decoded, which checks the version) may carry any number.
    let dense = match blob.version {
        v if (INT8_OUT_IN_VERSION..=FORMAT_VERSION).contains(&v) => DenseLayout::OutIn,
        v if (OLDEST_FORMAT_VERSION..INT8_OUT_IN_VERSION).contains(&v) => DenseLayout::InOut,
        found => {
            return Err(Error::UnsupportedVersion {
                found,
                supported: FORMAT_VERSION,
            });
        }
    };
    // A dense weight's shape in this blob's layout.
    let laid_out = |w: Weight| match dense {
        DenseLayout::OutIn => w.out_in(),
        DenseLayout::InOut => w,
    };
    if spec.layers.len() != arch.layers.len() {
        return Err(Error::InvalidQuantisation {
            reason: "the spec needs one entry per layer",
        });
    }
    // Every weight/bias pair gains a multiplier and a shift.
    let expected = (2 * tensor_count(arch)).saturating_sub(2);
    let mut r = TensorList::new(&blob.tensors, expected);
    let (mean, std) = r.statistics(walked.input)?;
    let input = qparams(spec.input)?;
    let mut cur = input;
    let mut steps = heapless::Vec::new();
    for (i, (shape, lq)) in walked.layers.iter().zip(&spec.layers).enumerate() {
        let index = u8::try_from(i).map_err(|_| Error::SizeOverflow)?;
        let out = qparams(lq.output)?;
        let keep = |reason| {
            if out == cur && lq.act == ActQuant::None {
                Ok(())
            } else {
                Err(Error::InvalidQuantisation { reason })
            }
        };
        let slots = [TensorSlot::LayerWeight(index), TensorSlot::LayerBias(index)];
        let zps = [cur.zero_point, out.zero_point];
        let mut take = |weight, reason| {
            let lin = linear(&mut r, slots, Owner::Layer(index), weight, zps)?;
            if lq.act != ActQuant::None {
                return Err(Error::InvalidQuantisation { reason });
            }
            Ok(lin)
        };
        let step = match *shape {
            LayerShape::Conv(shape) => QStep::Conv {
                shape,
                lin: take(
                    Weight::conv(&shape),
                    "a convolution has an activation rescale",
                )?,
            },
            LayerShape::Dense { inputs, outputs } => QStep::Dense {
                inputs,
                outputs,
                lin: take(
                    laid_out(Weight::dense(inputs, outputs)),
                    "a dense layer has an activation rescale",
                )?,
            },
            LayerShape::Flatten => {
                keep("Flatten must keep its input's quantisation")?;
                QStep::Nothing
            }
            LayerShape::Activation {
                act: Activation::Identity,
                ..
            } => {
                keep("Identity must keep its input's quantisation")?;
                QStep::Nothing
            }
            LayerShape::Activation {
                act: Activation::Relu,
                len,
            } => {
                keep("ReLU must keep its input's quantisation")?;
                QStep::Relu {
                    len,
                    zp: cur.zero_point,
                }
            }
            LayerShape::Activation {
                act: Activation::LeakyRelu { .. },
                len,
            } => match lq.act {
                ActQuant::LeakyRelu { identity, alpha }
                    if requant_ok(identity) && requant_ok(alpha) =>
                {
                    QStep::Leaky {
                        len,
                        in_zp: cur.zero_point,
                        out_zp: out.zero_point,
                        identity,
                        alpha,
                    }
                }
                _ => {
                    return Err(Error::InvalidQuantisation {
                        reason: "a leaky ReLU needs valid identity and alpha rescales",
                    });
                }
            },
        };
        cur = out;
        steps.push(step).map_err(|_| Error::SizeOverflow)?;
    }
    let hq = spec.heads;
    let mut head = |head: Head, q: Option<QParams>| -> Result<Option<QHead<'a>>> {
        match (walked.heads.weight(head), q) {
            (None, None) => Ok(None),
            (Some(weight), Some(q)) => {
                let q = qparams(q)?;
                let slots = [head.weight_slot(), head.bias_slot()];
                let zps = [cur.zero_point, q.zero_point];
                Ok(Some(QHead {
                    outputs: weight.outputs,
                    lin: linear(&mut r, slots, head.owner(), laid_out(weight), zps)?,
                    out: q,
                }))
            }
            _ => Err(Error::InvalidQuantisation {
                reason: "head quantisation does not match the heads",
            }),
        }
    };
    let mu = head(Head::Mu, hq.mu)?;
    let sigma = head(Head::Sigma, hq.sigma)?;
    let policy = head(Head::Policy, hq.policy)?;
    let value = head(Head::Value, hq.value)?;
    r.finish()?;
    Ok(QPlan {
        mean,
        std,
        input,
        steps,
        mu,
        sigma,
        policy,
        value,
        dense,
        sizes: walked.walk.sizes(walked.heads.features)?,
    })
}
