//! Load-time validation of an int8 blob: every tensor's name, shape and byte
//! length, every quantisation parameter's range, and the per-layer sizes the
//! forward pass needs.

use crate::blob::{
    ActQuant, Activation, Blob, F32Le, Layer, MAX_LAYERS, Precision, QParams, QuantSpec, Requant,
    TensorRef,
};
use crate::error::{Error, Owner, Result, TensorSlot};
use crate::kernels::conv2d::Conv2dShape;
use crate::model::{check_tensor, tensor_slots};

use super::linear::{I32Le, QLinear};

#[derive(Debug, Clone, Copy)]
pub(crate) enum QStep<'a> {
    Conv {
        shape: Conv2dShape,
        lin: QLinear<'a>,
    },
    Dense {
        inputs: usize,
        outputs: usize,
        lin: QLinear<'a>,
    },
    Relu {
        len: usize,
        zp: i32,
    },
    Leaky {
        len: usize,
        in_zp: i32,
        out_zp: i32,
        identity: Requant,
        alpha: Requant,
    },
    Nothing,
}

#[derive(Debug, Clone, Copy)]
pub(crate) struct QHead<'a> {
    pub outputs: usize,
    pub lin: QLinear<'a>,
    pub out: QParams,
}

#[derive(Debug, Clone)]
pub(crate) struct QPlan<'a> {
    pub input_len: usize,
    pub mean: F32Le<'a>,
    pub std: F32Le<'a>,
    pub input: QParams,
    pub steps: heapless::Vec<QStep<'a>, MAX_LAYERS>,
    pub features: usize,
    pub mu: Option<QHead<'a>>,
    pub sigma: Option<QHead<'a>>,
    pub policy: Option<QHead<'a>>,
    pub value: Option<QHead<'a>>,
    pub max_activation: usize,
    pub max_col: usize,
    pub params: usize,
    pub macs: usize,
}

struct Reader<'t, 'a> {
    list: core::slice::Iter<'t, TensorRef<'a>>,
    count: Error,
}

impl<'a> Reader<'_, 'a> {
    fn next(&mut self, slot: TensorSlot, shape: &[usize], elem: usize) -> Result<&'a [u8]> {
        let t = self.list.next().ok_or_else(|| self.count.clone())?;
        check_tensor(t, slot, shape, elem)
    }

    fn f32s(&mut self, slot: TensorSlot, shape: &[usize]) -> Result<F32Le<'a>> {
        let v = F32Le::new(self.next(slot, shape, 4)?);
        if let Some(element) = v.iter().position(|x| !x.is_finite()) {
            return Err(Error::NonFiniteWeight { slot, element });
        }
        Ok(v)
    }

    fn i32s(&mut self, slot: TensorSlot, shape: &[usize]) -> Result<I32Le<'a>> {
        Ok(I32Le::new(self.next(slot, shape, 4)?))
    }

    /// Weight, bias, multiplier and shift of one layer or head.
    fn linear(
        &mut self,
        w: TensorSlot,
        b: TensorSlot,
        owner: Owner,
        w_shape: &[usize],
        outputs: usize,
        [in_zp, out_zp]: [i32; 2],
    ) -> Result<QLinear<'a>> {
        let weight = self.next(w, w_shape, 1)?;
        if weight.iter().any(|&b| b as i8 == i8::MIN) {
            return Err(Error::InvalidQuantisation {
                reason: "an int8 weight is -128 (weights are symmetric in [-127, 127])",
            });
        }
        let bias = self.i32s(b, &[outputs])?;
        let multiplier = self.i32s(TensorSlot::Multiplier(owner), &[outputs])?;
        let shift = self.i32s(TensorSlot::Shift(owner), &[outputs])?;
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

fn dim(v: u16) -> usize {
    usize::from(v)
}

/// Validate an int8 blob and build its plan.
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
    let pre = blob.preprocess;
    let positive = |x: f32| x.is_finite() && x > 0.0;
    if !positive(pre.pixel_scale) || !positive(pre.clip) {
        return Err(Error::InvalidPreprocessing);
    }
    let arch = &blob.architecture;
    // The f32 walk validates the architecture itself (structural errors come
    // first, as for f32 blobs); its slot list gives the f32 tensor count.
    let slots = tensor_slots(arch)?;
    // Every weight/bias pair gains a multiplier and a shift.
    let expected = (2 * slots.len()).saturating_sub(2);
    let count = Error::TensorCount {
        expected,
        found: blob.tensors.len(),
    };
    if spec.layers.len() != arch.layers.len() {
        return Err(Error::InvalidQuantisation {
            reason: "the spec needs one entry per layer",
        });
    }
    let mut r = Reader {
        list: blob.tensors.iter(),
        count: count.clone(),
    };
    let input = [
        dim(arch.input.channels),
        dim(arch.input.height),
        dim(arch.input.width),
    ];
    let input_len = input
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or(Error::InvalidInputShape)?;
    let mean = r.f32s(TensorSlot::InputMean, &input)?;
    let std = r.f32s(TensorSlot::InputStd, &input)?;
    if let Some(element) = std.iter().position(|s| s <= 0.0) {
        return Err(Error::NonPositiveStd { element });
    }
    let mut cur = qparams(spec.input)?;
    let [mut c, mut h, mut w] = input;
    let mut flat: Option<usize> = None;
    let mut steps = heapless::Vec::new();
    let (mut max_activation, mut max_col, mut params, mut macs) =
        (input_len, 0usize, 0usize, 0usize);
    let add = |a: usize, b: usize| a.checked_add(b).ok_or(Error::SizeOverflow);
    for (i, (layer, lq)) in arch.layers.iter().zip(&spec.layers).enumerate() {
        let index = u8::try_from(i).map_err(|_| Error::SizeOverflow)?;
        let out = qparams(lq.output)?;
        let len = flat.unwrap_or(c * h * w);
        let keep = |reason| {
            if out == cur && lq.act == ActQuant::None {
                Ok(())
            } else {
                Err(Error::InvalidQuantisation { reason })
            }
        };
        let step = match *layer {
            Layer::Conv2d {
                out_channels,
                kernel,
                stride,
                padding,
            } => {
                let shape = Conv2dShape {
                    in_c: c,
                    in_h: h,
                    in_w: w,
                    out_c: dim(out_channels),
                    kernel: kernel.map(dim),
                    stride: stride.map(dim),
                    padding: padding.map(dim),
                };
                let [oh, ow] = shape.out_hw().ok_or(Error::SizeOverflow)?;
                let k = c * shape.kernel[0] * shape.kernel[1];
                let lin = r.linear(
                    TensorSlot::LayerWeight(index),
                    TensorSlot::LayerBias(index),
                    Owner::Layer(index),
                    &[shape.out_c, c, shape.kernel[0], shape.kernel[1]],
                    shape.out_c,
                    [cur.zero_point, out.zero_point],
                )?;
                if lq.act != ActQuant::None {
                    return Err(Error::InvalidQuantisation {
                        reason: "a convolution has an activation rescale",
                    });
                }
                params = add(params, add(shape.out_c * k, shape.out_c)?)?;
                macs = add(macs, shape.macs().ok_or(Error::SizeOverflow)?)?;
                max_col = max_col.max(k);
                (c, h, w) = (shape.out_c, oh, ow);
                QStep::Conv { shape, lin }
            }
            Layer::Dense { out: n } => {
                let inputs = flat.ok_or(Error::SizeOverflow)?;
                let outputs = usize::try_from(n).map_err(|_| Error::SizeOverflow)?;
                let lin = r.linear(
                    TensorSlot::LayerWeight(index),
                    TensorSlot::LayerBias(index),
                    Owner::Layer(index),
                    &[inputs, outputs],
                    outputs,
                    [cur.zero_point, out.zero_point],
                )?;
                if lq.act != ActQuant::None {
                    return Err(Error::InvalidQuantisation {
                        reason: "a dense layer has an activation rescale",
                    });
                }
                params = add(params, add(inputs * outputs, outputs)?)?;
                macs = add(macs, inputs * outputs)?;
                flat = Some(outputs);
                QStep::Dense {
                    inputs,
                    outputs,
                    lin,
                }
            }
            Layer::Flatten => {
                keep("Flatten must keep its input's quantisation")?;
                flat = Some(len);
                QStep::Nothing
            }
            Layer::Activation(Activation::Identity) => {
                keep("Identity must keep its input's quantisation")?;
                QStep::Nothing
            }
            Layer::Activation(Activation::Relu) => {
                keep("ReLU must keep its input's quantisation")?;
                QStep::Relu {
                    len,
                    zp: cur.zero_point,
                }
            }
            Layer::Activation(Activation::LeakyRelu { .. }) => match lq.act {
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
        max_activation = max_activation.max(flat.unwrap_or(c * h * w));
        steps.push(step).map_err(|_| Error::SizeOverflow)?;
    }
    let features = flat.ok_or(Error::InvalidHead {
        reason: "the trunk output is not flat: end the trunk with Flatten",
    })?;
    let heads = arch.heads;
    let hq = spec.heads;
    let mut head = |n: Option<u16>, q: Option<QParams>, w, b, owner| -> Result<Option<QHead<'a>>> {
        match (n, q) {
            (None, None) => Ok(None),
            (Some(n), Some(q)) => {
                let outputs = dim(n);
                let q = qparams(q)?;
                let lin = r.linear(
                    w,
                    b,
                    owner,
                    &[features, outputs],
                    outputs,
                    [cur.zero_point, q.zero_point],
                )?;
                params = add(params, add(features * outputs, outputs)?)?;
                macs = add(macs, features * outputs)?;
                Ok(Some(QHead {
                    outputs,
                    lin,
                    out: q,
                }))
            }
            _ => Err(Error::InvalidQuantisation {
                reason: "head quantisation does not match the heads",
            }),
        }
    };
    let mu = head(
        heads.latent,
        hq.mu,
        TensorSlot::MuWeight,
        TensorSlot::MuBias,
        Owner::Mu,
    )?;
    let sigma = head(
        heads.latent,
        hq.sigma,
        TensorSlot::SigmaWeight,
        TensorSlot::SigmaBias,
        Owner::Sigma,
    )?;
    let policy = head(
        heads.policy_actions,
        hq.policy,
        TensorSlot::PolicyWeight,
        TensorSlot::PolicyBias,
        Owner::Policy,
    )?;
    let value = head(
        heads.value_outputs,
        hq.value,
        TensorSlot::ValueWeight,
        TensorSlot::ValueBias,
        Owner::Value,
    )?;
    if r.list.len() != 0 {
        return Err(count);
    }
    Ok(QPlan {
        input_len,
        mean,
        std,
        input: qparams(spec.input)?,
        steps,
        features,
        mu,
        sigma,
        policy,
        value,
        max_activation,
        max_col,
        params,
        macs,
    })
}
