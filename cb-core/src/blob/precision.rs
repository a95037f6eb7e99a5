//! The numeric precision of a blob's network, and for int8 blobs the
//! quantisation parameters of every activation tensor.
//!
//! int8 follows TensorFlow Lite Micro's scheme: `real = (q - zero_point) *
//! scale`. Weights are int8 in `[-127, 127]` with one scale per output channel
//! and zero point 0; activations are int8 in `[-128, 127]` with one scale and
//! zero point per tensor; biases are int32 with scale `s_in * s_w[c]`. The
//! per-channel rescale `s_in * s_w[c] / s_out` is stored, ready to use, as a
//! fixed-point [`Requant`] tensor pair, so a device needs no float to run the
//! network.

use serde::{Deserialize, Serialize};

use super::arch::MAX_LAYERS;

/// Precision of the network's weights and arithmetic.
///
/// The int8 variant is large (a fixed-capacity spec per layer) because the
/// crate cannot box without `alloc`; a blob holds one, so the size is moot.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Precision {
    /// f32 weights and arithmetic.
    F32,
    /// int8 weights and activations, int32 accumulators.
    Int8(QuantSpec),
}

/// Scale and zero point of one int8 activation tensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QParams {
    /// Real value of one quantisation step (> 0, finite).
    pub scale: f32,
    /// The int8 value that represents real 0, in `[-128, 127]`.
    pub zero_point: i32,
}

impl QParams {
    /// Real value of `q`.
    pub fn dequantise(&self, q: i8) -> f32 {
        (i32::from(q) - self.zero_point) as f32 * self.scale
    }

    /// Whether the scale is positive and finite and the zero point an int8.
    pub fn is_valid(&self) -> bool {
        self.scale.is_finite() && self.scale > 0.0 && (-128..=127).contains(&self.zero_point)
    }
}

/// A real multiplier `m` as TFLM stores it: `m = multiplier * 2^(shift - 31)`
/// with `multiplier` in `[2^30, 2^31)` (or 0 for `m = 0`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Requant {
    /// Q31 mantissa.
    pub multiplier: i32,
    /// Power-of-two exponent (positive: left shift).
    pub shift: i32,
}

/// What an activation layer does in int8.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ActQuant {
    /// No rescale: Flatten, Identity, ReLU (clamps at the zero point) and the
    /// outputs of convolutions and dense layers, whose rescale is per channel
    /// in their tensors.
    None,
    /// Leaky ReLU as TFLM computes it: `x - zp_in` rescaled by `identity` when
    /// non-negative, by `alpha` (slope folded in) when negative.
    LeakyRelu {
        /// `s_in / s_out`.
        identity: Requant,
        /// `slope * s_in / s_out`.
        alpha: Requant,
    },
}

/// Quantisation of one layer's output.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LayerQuant {
    /// Output activation scale and zero point (for Flatten, Identity and
    /// ReLU: equal to the input's).
    pub output: QParams,
    /// Rescale of an activation layer.
    pub act: ActQuant,
}

/// Output quantisation of each head that exists.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeadsQuant {
    /// Posterior mean.
    pub mu: Option<QParams>,
    /// Sigma pre-activation (before softplus).
    pub sigma: Option<QParams>,
    /// Policy logits.
    pub policy: Option<QParams>,
    /// Value outputs.
    pub value: Option<QParams>,
}

/// Every activation's quantisation in an int8 blob.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QuantSpec {
    /// The normalised network input.
    pub input: QParams,
    /// One entry per architecture layer, in order.
    pub layers: heapless::Vec<LayerQuant, MAX_LAYERS>,
    /// The heads' outputs.
    pub heads: HeadsQuant,
}
