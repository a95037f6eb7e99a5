//! Seeded random models: the reference architectures of the project and
//! burn-like random initialisation, for tests, benchmarks, fuzz seeds and demos.

use cb_core::blob::{Activation, Architecture, Heads, InputShape, Layer, Preprocess};
use cb_core::{SlotSpec, TensorSlot};
use rand::{Rng, SeedableRng, rngs::StdRng};

use crate::{BlobError, OwnedBlob};

/// The leaky-ReLU slope of the authors' TensorFlow code (`tf.nn.leaky_relu`).
pub const LEAKY_SLOPE: f32 = 0.2;

fn conv(out_channels: u16, k: u16, s: u16) -> Layer {
    Layer::Conv2d {
        out_channels,
        kernel: [k, k],
        stride: [s, s],
        padding: [0, 0],
    }
}

fn leaky() -> Layer {
    Layer::Activation(Activation::LeakyRelu { slope: LEAKY_SLOPE })
}

fn arch(input: InputShape, layers: &[Layer], latent: u16) -> Architecture {
    Architecture {
        input,
        layers: heapless::Vec::from_slice(layers).unwrap_or_default(),
        heads: Heads {
            latent: Some(latent),
            policy_actions: None,
            value_outputs: None,
        },
    }
}

/// The paper's Atari compressor (authors' code): 1x84x84 input, convs
/// 32/8x8/s4, 64/4x4/s2, 64/3x3/s1 with leaky ReLU, flatten, mu and sigma heads
/// of size K = 64.
pub fn atari_compressor() -> Architecture {
    let input = InputShape {
        channels: 1,
        height: 84,
        width: 84,
    };
    let layers = [
        conv(32, 8, 4),
        leaky(),
        conv(64, 4, 2),
        leaky(),
        conv(64, 3, 1),
        leaky(),
        Layer::Flatten,
    ];
    arch(input, &layers, 64)
}

/// The small onboard compressor: 1x42x42 input, convs 16/4x4/s2, 32/4x4/s2,
/// 32/3x3/s1 with leaky ReLU, flatten, K = 64.
pub fn small_compressor() -> Architecture {
    let input = InputShape {
        channels: 1,
        height: 42,
        width: 42,
    };
    let layers = [
        conv(16, 4, 2),
        leaky(),
        conv(32, 4, 2),
        leaky(),
        conv(32, 3, 1),
        leaky(),
        Layer::Flatten,
    ];
    arch(input, &layers, 64)
}

/// A tiny compressor for tests whose blob is about 1.5 KB: 1x8x8 input, conv
/// 4/3x3/s2 (3x3 output), leaky ReLU, flatten (36), dense 8, leaky ReLU, K = 4.
pub fn tiny_compressor() -> Architecture {
    let input = InputShape {
        channels: 1,
        height: 8,
        width: 8,
    };
    let layers = [
        conv(4, 3, 2),
        leaky(),
        Layer::Flatten,
        Layer::Dense { out: 8 },
        leaky(),
    ];
    arch(input, &layers, 4)
}

/// Fan-in of a weight slot: `in * kh * kw` for a conv, `in` for a dense layer.
fn fan_in(spec: &SlotSpec) -> usize {
    match spec.shape.as_slice() {
        [_, i, kh, kw] => i * kh * kw,
        [i, _] => *i,
        _ => 1,
    }
}

/// Random tensors for `architecture`, reproducible from `seed`: weights and
/// biases uniform in `+-1/sqrt(fan_in)` (burn's and PyTorch's default), the
/// observation mean uniform in `[0.3, 0.7]` and std in `[0.1, 0.4]`.
pub fn random_blob(architecture: Architecture, seed: u64) -> Result<OwnedBlob, BlobError> {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut weight_fan_in = 1;
    OwnedBlob::build(architecture, Preprocess::default(), |spec| {
        let n: usize = spec.shape.iter().product();
        let (lo, hi) = match spec.slot {
            TensorSlot::InputMean => (0.3, 0.7),
            TensorSlot::InputStd => (0.1, 0.4),
            TensorSlot::LayerBias(_)
            | TensorSlot::MuBias
            | TensorSlot::SigmaBias
            | TensorSlot::PolicyBias
            | TensorSlot::ValueBias => {
                let b = 1.0 / (weight_fan_in as f32).sqrt();
                (-b, b)
            }
            _ => {
                weight_fan_in = fan_in(spec).max(1);
                let b = 1.0 / (weight_fan_in as f32).sqrt();
                (-b, b)
            }
        };
        (0..n).map(|_| rng.random_range(lo..hi)).collect()
    })
}

/// A random observation in `[0, 1]` of `len` elements.
pub fn random_observation(len: usize, seed: u64) -> Vec<f32> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..len).map(|_| rng.random_range(0.0..1.0)).collect()
}
