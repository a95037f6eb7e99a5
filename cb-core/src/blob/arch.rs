//! The architecture description: input shape, trunk layer stack and heads.
//!
//! This is the single source of truth for a network's shape. The trainer builds
//! its burn modules from it, the blob carries it, and [`crate::Model`] validates
//! the tensors against it.

use serde::{Deserialize, Serialize};

/// Most trunk layers a blob may hold (activations and flatten count as layers).
pub const MAX_LAYERS: usize = 16;

/// Shape of one observation, channels-first (`C x H x W`), as burn's `NCHW`
/// without the batch dimension.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputShape {
    /// Number of channels (1 for greyscale frames).
    pub channels: u16,
    /// Height in pixels.
    pub height: u16,
    /// Width in pixels.
    pub width: u16,
}

/// An element-wise activation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Activation {
    /// `f(x) = x`.
    Identity,
    /// `f(x) = max(x, 0)`.
    Relu,
    /// `f(x) = x` for `x >= 0`, `slope * x` otherwise (burn's `LeakyRelu`,
    /// TensorFlow's default slope is 0.2, PyTorch's 0.01).
    LeakyRelu {
        /// Multiplier for negative inputs.
        slope: f32,
    },
}

/// One layer of the trunk that maps the observation to a feature vector.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Layer {
    /// 2-D cross-correlation with bias (burn's `Conv2d`, groups 1, dilation 1,
    /// explicit zero padding). Takes and gives a `C x H x W` tensor; output size
    /// `(H + 2 * padding - kernel) / stride + 1` per axis (floor division).
    Conv2d {
        /// Number of output channels.
        out_channels: u16,
        /// Kernel size `[height, width]`.
        kernel: [u16; 2],
        /// Stride `[vertical, horizontal]`.
        stride: [u16; 2],
        /// Zero padding `[vertical, horizontal]`, added on both sides.
        padding: [u16; 2],
    },
    /// Fully connected layer with bias (burn's `Linear`) on a flat vector.
    Dense {
        /// Number of outputs.
        out: u32,
    },
    /// Reshape `C x H x W` to a flat vector in `c, h, w` order (row-major, as
    /// burn's `flatten` of an `NCHW` tensor). A no-op on a flat vector.
    Flatten,
    /// An element-wise activation.
    Activation(Activation),
}

/// The heads on the trunk's flat feature vector. At least one must be present.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Heads {
    /// Size `K` of the latent of the Gaussian compressor head: dense `mu` of size
    /// `K` and dense `sigma` of size `K` through softplus. `None` for a model
    /// without a novelty bonus (a policy).
    pub latent: Option<u16>,
    /// Number of actions of a policy-logits head (dense, no activation).
    pub policy_actions: Option<u16>,
    /// Number of outputs of a value head (dense, no activation; 2 for PPO's
    /// extrinsic and intrinsic values).
    pub value_outputs: Option<u16>,
}

/// A whole network: what the trainer builds and what the blob describes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Architecture {
    /// Shape of one observation.
    pub input: InputShape,
    /// Trunk layers, applied in order.
    pub layers: heapless::Vec<Layer, MAX_LAYERS>,
    /// Heads on the trunk's output.
    pub heads: Heads,
}
