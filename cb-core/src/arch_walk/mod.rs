//! The one walk over an architecture that the f32 and int8 plans (and
//! [`crate::tensor_slots`]) share: the shape that reaches every layer, the
//! structural checks on it, and the sizes that follow (parameters, MACs,
//! activation and patch scratch). Each plan keeps only what is specific to
//! its precision: which tensors it reads and what it makes of them.
//!
//! [`Walk`] goes one layer at a time, so the f32 plan can read each layer's
//! tensors as the layer comes up (its errors come in that order); [`walk`]
//! runs the whole walk first, for callers that want every structural error
//! before any tensor is looked at.

mod shapes;

pub(crate) use shapes::{Head, HeadSizes, LayerShape, Sizes, Weight};

use crate::blob::{Activation, Architecture, Heads, InputShape, Layer, MAX_LAYERS};
use crate::error::{Error, Result};
use crate::kernels::conv2d::Conv2dShape;

/// The shape that reaches the next layer.
#[derive(Debug, Clone, Copy)]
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

/// Elements of a convolution's output, `out_c * out_h * out_w`
/// ([`Error::SizeOverflow`] past the address space).
pub(crate) fn conv_out_len(s: &Conv2dShape) -> Result<usize> {
    s.positions()
        .and_then(|p| p.checked_mul(s.out_c))
        .ok_or(Error::SizeOverflow)
}

fn add(a: usize, b: usize) -> Result<usize> {
    a.checked_add(b).ok_or(Error::SizeOverflow)
}

fn mul(a: usize, b: usize) -> Result<usize> {
    a.checked_mul(b).ok_or(Error::SizeOverflow)
}

fn dim(v: u16) -> usize {
    usize::from(v)
}

/// An architecture walked layer by layer: call [`Walk::layer`] for each trunk
/// layer in order, then [`Walk::heads`], [`Walk::head`] for each head the
/// model has, and [`Walk::sizes`].
#[derive(Debug, Clone)]
pub(crate) struct Walk {
    input: [usize; 3],
    input_len: usize,
    shape: Shape,
    max_activation: usize,
    max_packed: usize,
    max_patch: usize,
    /// `None` once the count overflows; reported by [`Walk::sizes`], after the
    /// plans have checked every tensor (whose bytes bound the count).
    params: Option<usize>,
    macs: usize,
}

impl Walk {
    /// Start at the input: [`Error::InvalidInputShape`] for a zero or too
    /// large dimension.
    pub fn new(input: &InputShape) -> Result<Self> {
        let input = [dim(input.channels), dim(input.height), dim(input.width)];
        if input.contains(&0) {
            return Err(Error::InvalidInputShape);
        }
        let input_len = Shape::Chw(input).len().ok_or(Error::InvalidInputShape)?;
        Ok(Self {
            input,
            input_len,
            shape: Shape::Chw(input),
            max_activation: input_len,
            max_packed: 0,
            max_patch: 0,
            params: Some(0),
            macs: 0,
        })
    }

    /// The input shape `[C, H, W]` (also the normaliser statistics' shape).
    pub fn input(&self) -> [usize; 3] {
        self.input
    }

    fn count_params(&mut self, weight: Weight) {
        self.params = weight
            .shape()
            .iter()
            .try_fold(1usize, |a, &d| a.checked_mul(d))
            .and_then(|w| w.checked_add(weight.outputs))
            .and_then(|n| self.params?.checked_add(n));
    }

    /// Trunk layer `index`: check it can run on the shape that reaches it
    /// ([`Error::InvalidLayer`] otherwise) and move past it.
    pub fn layer(&mut self, index: u8, layer: &Layer) -> Result<LayerShape> {
        let bad = |reason| Error::InvalidLayer { index, reason };
        let step = match *layer {
            Layer::Conv2d {
                out_channels,
                kernel,
                stride,
                padding,
            } => {
                let Shape::Chw([c, h, w]) = self.shape else {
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
                self.max_packed = self
                    .max_packed
                    .max(conv.col_len().ok_or(Error::SizeOverflow)?);
                self.max_patch = self
                    .max_patch
                    .max(conv.patch_len().ok_or(Error::SizeOverflow)?);
                self.macs = add(self.macs, conv.macs().ok_or(Error::SizeOverflow)?)?;
                self.shape = Shape::Chw([conv.out_c, oh, ow]);
                LayerShape::Conv(conv)
            }
            Layer::Dense { out } => {
                let Shape::Flat(inputs) = self.shape else {
                    return Err(bad(
                        "a dense layer needs a flat input: add Flatten before it",
                    ));
                };
                let outputs = usize::try_from(out).map_err(|_| Error::SizeOverflow)?;
                if outputs == 0 {
                    return Err(bad("a dense layer needs at least one output"));
                }
                self.macs = add(self.macs, mul(inputs, outputs)?)?;
                self.shape = Shape::Flat(outputs);
                LayerShape::Dense { inputs, outputs }
            }
            Layer::Flatten => {
                self.shape = Shape::Flat(self.shape.len().ok_or(Error::SizeOverflow)?);
                LayerShape::Flatten
            }
            Layer::Activation(act) => {
                if let Activation::LeakyRelu { slope } = act
                    && !slope.is_finite()
                {
                    return Err(bad("leaky ReLU slope is not finite"));
                }
                LayerShape::Activation {
                    act,
                    len: self.shape.len().ok_or(Error::SizeOverflow)?,
                }
            }
        };
        if let Some(weight) = step.weight() {
            self.count_params(weight);
        }
        self.max_activation = self
            .max_activation
            .max(self.shape.len().ok_or(Error::SizeOverflow)?);
        Ok(step)
    }

    /// After the last trunk layer: check the heads can run on its output
    /// ([`Error::InvalidHead`], [`Error::NoHeads`]).
    pub fn heads(&self, heads: &Heads) -> Result<HeadSizes> {
        let Shape::Flat(features) = self.shape else {
            return Err(Error::InvalidHead {
                reason: "the trunk output is not flat: end the trunk with Flatten",
            });
        };
        if heads.latent.is_none() && heads.policy_actions.is_none() && heads.value_outputs.is_none()
        {
            return Err(Error::NoHeads);
        }
        let nonzero = |n: Option<u16>, reason| match n {
            Some(0) => Err(Error::InvalidHead { reason }),
            other => Ok(other.map(dim)),
        };
        Ok(HeadSizes {
            features,
            latent: nonzero(heads.latent, "the latent size is zero")?,
            actions: nonzero(heads.policy_actions, "the policy has zero actions")?,
            values: nonzero(heads.value_outputs, "the value head has zero outputs")?,
        })
    }

    /// Count one dense head of `outputs` on `features` (its MACs and
    /// parameters).
    pub fn head(&mut self, features: usize, outputs: usize) -> Result<()> {
        self.macs = add(self.macs, mul(features, outputs)?)?;
        self.count_params(Weight::dense(features, outputs));
        Ok(())
    }

    /// The sizes of the whole walk; `features` from [`Walk::heads`].
    pub fn sizes(&self, features: usize) -> Result<Sizes> {
        Ok(Sizes {
            input_len: self.input_len,
            features,
            max_activation: self.max_activation,
            max_packed: self.max_packed,
            max_patch: self.max_patch,
            params: self.params.ok_or(Error::SizeOverflow)?,
            macs: self.macs,
        })
    }
}

/// A whole architecture, walked.
#[derive(Debug, Clone)]
pub(crate) struct ArchShape {
    /// The input shape `[C, H, W]`.
    pub input: [usize; 3],
    /// Every trunk layer, in order.
    pub layers: heapless::Vec<LayerShape, MAX_LAYERS>,
    /// The heads.
    pub heads: HeadSizes,
    /// The walk, finished (for [`Walk::sizes`]).
    pub walk: Walk,
}

/// Walk all of `arch` (every layer, then every head) before any tensor is
/// read: the structural errors of [`Walk`], in the same order.
pub(crate) fn walk(arch: &Architecture) -> Result<ArchShape> {
    let mut walk = Walk::new(&arch.input)?;
    let mut layers = heapless::Vec::new();
    for (i, layer) in arch.layers.iter().enumerate() {
        let index = u8::try_from(i).map_err(|_| Error::SizeOverflow)?;
        let step = walk.layer(index, layer)?;
        layers.push(step).map_err(|_| Error::SizeOverflow)?;
    }
    let heads = walk.heads(&arch.heads)?;
    for head in Head::ALL {
        if let Some(n) = heads.outputs(head) {
            walk.head(heads.features, n)?;
        }
    }
    Ok(ArchShape {
        input: walk.input(),
        layers,
        heads,
        walk,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arch(input: [u16; 3], layers: &[Layer], heads: [Option<u16>; 3]) -> Architecture {
        Architecture {
            input: InputShape {
                channels: input[0],
                height: input[1],
                width: input[2],
            },
            layers: heapless::Vec::from_slice(layers).unwrap(),
            heads: Heads {
                latent: heads[0],
                policy_actions: heads[1],
                value_outputs: heads[2],
            },
        }
    }

    fn conv(out_channels: u16, k: u16, s: u16, p: u16) -> Layer {
        Layer::Conv2d {
            out_channels,
            kernel: [k, k],
            stride: [s, s],
            padding: [p, p],
        }
    }

    #[test]
    fn sizes_by_hand() {
        // 1x8x8 -> conv 4@3x3 -> 4x6x6 (144) -> flatten -> dense 10 -> heads
        // mu, sigma (3 each) and policy (2).
        let a = arch(
            [1, 8, 8],
            &[
                conv(4, 3, 1, 0),
                Layer::Activation(Activation::LeakyRelu { slope: 0.2 }),
                Layer::Flatten,
                Layer::Dense { out: 10 },
            ],
            [Some(3), Some(2), None],
        );
        let w = walk(&a).unwrap();
        assert_eq!(w.input, [1, 8, 8]);
        assert_eq!(w.layers.len(), 4);
        assert_eq!(w.layers[0].weight().unwrap().shape(), &[4, 1, 3, 3]);
        assert!(matches!(
            w.layers[1],
            LayerShape::Activation { len: 144, .. }
        ));
        assert!(w.layers[2].weight().is_none());
        assert_eq!(w.layers[3].weight().unwrap().shape(), &[144, 10]);
        assert_eq!(w.heads.weight(Head::Sigma).unwrap().shape(), &[10, 3]);
        assert!(w.heads.weight(Head::Value).is_none());
        let s = w.walk.sizes(w.heads.features).unwrap();
        assert_eq!((s.input_len, s.features, s.max_activation), (64, 10, 144));
        // 4 * 9 + 4, 144 * 10 + 10, 2 * (10 * 3 + 3), 10 * 2 + 2.
        assert_eq!(s.params, 40 + 1450 + 66 + 22);
        // 9 taps x 36 positions x 4 channels, 144 x 10, 10 x (3 + 3 + 2).
        assert_eq!(s.macs, 1296 + 1440 + 80);
        assert_eq!(s.max_patch, 9);
        let nr = crate::kernels::gemm::NR;
        assert_eq!(s.max_packed, 36usize.div_ceil(nr) * 9 * nr);
        assert_eq!(
            conv_out_len(&match w.layers[0] {
                LayerShape::Conv(c) => c,
                _ => unreachable!(),
            }),
            Ok(144)
        );
    }

    #[test]
    fn structural_errors() {
        let heads = [Some(2), None, None];
        let err = |a: Architecture| walk(&a).unwrap_err();
        assert_eq!(
            err(arch([0, 4, 4], &[Layer::Flatten], heads)),
            Error::InvalidInputShape
        );
        assert!(matches!(
            err(arch([1, 4, 4], &[Layer::Dense { out: 3 }], heads)),
            Error::InvalidLayer { index: 0, .. }
        ));
        assert!(matches!(
            err(arch([1, 4, 4], &[Layer::Flatten, conv(2, 1, 1, 0)], heads)),
            Error::InvalidLayer { index: 1, .. }
        ));
        assert!(matches!(
            err(arch([1, 4, 4], &[conv(2, 7, 1, 1)], heads)),
            Error::InvalidLayer { index: 0, .. }
        ));
        assert!(matches!(
            err(arch([1, 4, 4], &[conv(2, 3, 1, 0)], heads)),
            Error::InvalidHead { .. }
        ));
        assert_eq!(
            err(arch([1, 4, 4], &[Layer::Flatten], [None; 3])),
            Error::NoHeads
        );
        assert!(matches!(
            err(arch([1, 4, 4], &[Layer::Flatten], [Some(2), Some(0), None])),
            Error::InvalidHead { .. }
        ));
    }

    #[test]
    fn a_layer_error_comes_before_a_later_head_error() {
        // Both the dense layer (no Flatten before it) and the heads (none) are
        // wrong: the walk reports the layer, as the plans always have.
        let a = arch([1, 4, 4], &[Layer::Dense { out: 3 }], [None; 3]);
        assert!(matches!(
            walk(&a).unwrap_err(),
            Error::InvalidLayer { index: 0, .. }
        ));
    }
}
