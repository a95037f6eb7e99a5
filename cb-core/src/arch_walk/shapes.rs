//! What the walk yields: each trunk layer's shape, the weight shapes of
//! layers and heads, the heads' sizes, and the sizes a plan keeps.

use crate::blob::{Activation, MAX_RANK};
use crate::error::{Owner, TensorSlot};
use crate::kernels::conv2d::Conv2dShape;

/// What one trunk layer is, with every size it runs on.
#[derive(Debug, Clone, Copy)]
pub(crate) enum LayerShape {
    /// A convolution and its geometry.
    Conv(Conv2dShape),
    /// A dense layer from `inputs` to `outputs` elements.
    Dense {
        /// Length of the flat input.
        inputs: usize,
        /// Length of the flat output.
        outputs: usize,
    },
    /// Flatten: free, activations are stored `c, h, w` row-major already.
    Flatten,
    /// An element-wise activation on `len` elements.
    Activation {
        /// Which activation.
        act: Activation,
        /// Elements it runs on.
        len: usize,
    },
}

/// The weight shape of a layer or head and its number of outputs (the length
/// of its bias), in burn's layout (f32 blobs, and int8 blobs before format
/// version 3; [`Weight::out_in`] gives a dense weight's int8 shape from
/// version 3 on).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Weight {
    dims: [usize; MAX_RANK],
    rank: usize,
    /// Output channels or features: the bias length.
    pub outputs: usize,
}

impl Weight {
    /// A convolution's weight, `[out_c, in_c, kh, kw]`.
    pub fn conv(s: &Conv2dShape) -> Self {
        Weight {
            dims: [s.out_c, s.in_c, s.kernel[0], s.kernel[1]],
            rank: 4,
            outputs: s.out_c,
        }
    }

    /// A dense layer's or head's weight, `[inputs, outputs]`.
    pub fn dense(inputs: usize, outputs: usize) -> Self {
        Weight {
            dims: [inputs, outputs, 0, 0],
            rank: 2,
            outputs,
        }
    }

    /// A dense weight as int8 blobs from format version 3 store it,
    /// `[outputs, inputs]` (TFLite's fully-connected layout: each output's
    /// weights contiguous); a convolution's weight is returned as it is.
    pub fn out_in(self) -> Self {
        match self.dims {
            [inputs, outputs, 0, 0] if self.rank == 2 => Weight {
                dims: [outputs, inputs, 0, 0],
                ..self
            },
            _ => self,
        }
    }

    /// The weight's dimensions, outermost first.
    pub fn shape(&self) -> &[usize] {
        self.dims.get(..self.rank).unwrap_or(&self.dims)
    }
}

impl LayerShape {
    /// The layer's weight, if it has one (convolutions and dense layers):
    /// `[out_c, in_c, kh, kw]` or `[inputs, outputs]`.
    pub fn weight(&self) -> Option<Weight> {
        match self {
            LayerShape::Conv(s) => Some(Weight::conv(s)),
            LayerShape::Dense { inputs, outputs } => Some(Weight::dense(*inputs, *outputs)),
            LayerShape::Flatten | LayerShape::Activation { .. } => None,
        }
    }
}

/// One dense head on the trunk's features, in blob order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Head {
    /// The compressor's posterior mean.
    Mu,
    /// The compressor's sigma pre-activation.
    Sigma,
    /// Policy logits.
    Policy,
    /// Values.
    Value,
}

impl Head {
    /// The heads in blob order.
    pub const ALL: [Head; 4] = [Head::Mu, Head::Sigma, Head::Policy, Head::Value];

    /// Slot of the head's weight.
    pub fn weight_slot(self) -> TensorSlot {
        match self {
            Head::Mu => TensorSlot::MuWeight,
            Head::Sigma => TensorSlot::SigmaWeight,
            Head::Policy => TensorSlot::PolicyWeight,
            Head::Value => TensorSlot::ValueWeight,
        }
    }

    /// Slot of the head's bias.
    pub fn bias_slot(self) -> TensorSlot {
        match self {
            Head::Mu => TensorSlot::MuBias,
            Head::Sigma => TensorSlot::SigmaBias,
            Head::Policy => TensorSlot::PolicyBias,
            Head::Value => TensorSlot::ValueBias,
        }
    }

    /// Owner of the head's int8 requantisation tensors.
    pub fn owner(self) -> Owner {
        match self {
            Head::Mu => Owner::Mu,
            Head::Sigma => Owner::Sigma,
            Head::Policy => Owner::Policy,
            Head::Value => Owner::Value,
        }
    }
}

/// The heads' sizes, checked: at least one head, none of size zero.
#[derive(Debug, Clone, Copy)]
pub(crate) struct HeadSizes {
    /// Length of the trunk's flat output, every head's input.
    pub features: usize,
    /// Latent size `K` of the compressor (mu and sigma heads).
    pub latent: Option<usize>,
    /// Actions of the policy head.
    pub actions: Option<usize>,
    /// Outputs of the value head.
    pub values: Option<usize>,
}

impl HeadSizes {
    /// Outputs of `head`, if the model has it.
    pub fn outputs(&self, head: Head) -> Option<usize> {
        match head {
            Head::Mu | Head::Sigma => self.latent,
            Head::Policy => self.actions,
            Head::Value => self.values,
        }
    }

    /// The weight of `head` (`[features, outputs]`), if the model has it.
    pub fn weight(&self, head: Head) -> Option<Weight> {
        self.outputs(head).map(|n| Weight::dense(self.features, n))
    }
}

/// The sizes a plan keeps, from a finished walk.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sizes {
    /// Elements of one observation (`C * H * W`).
    pub input_len: usize,
    /// Length of the trunk's flat feature vector.
    pub features: usize,
    /// Largest activation, in elements (two buffers of this size ping-pong).
    pub max_activation: usize,
    /// Largest f32 packed-patch buffer of any convolution
    /// ([`Conv2dShape::col_len`]), in f32.
    pub max_packed: usize,
    /// Largest single patch of any convolution (`in_c * kh * kw`,
    /// [`Conv2dShape::patch_len`]): the int8 gather buffer, in bytes.
    pub max_patch: usize,
    /// Trainable parameters (weights and biases; normaliser statistics and
    /// requantisation tensors excluded).
    pub params: usize,
    /// Multiply-accumulates of one forward pass through the trunk and every
    /// head.
    pub macs: usize,
}
