//! Seeded random architectures for the tests that run cb-core on many
//! models (`reference.rs`, `int8_levels.rs`): convolutions with random kernel,
//! stride and padding, dense layers, every activation, all heads.

use cb_core::blob::{Activation, Architecture, Heads, InputShape, Layer};
use rand::{Rng, rngs::StdRng};

/// Upper bounds of a random architecture's sizes.
pub struct Limits {
    /// Input channels.
    pub channels: usize,
    /// Input height and width (each drawn from `4..=side`).
    pub side: usize,
    /// Output channels of a convolution.
    pub conv_out: usize,
    /// Outputs of a dense layer.
    pub dense_out: u32,
    /// Latent size K.
    pub latent: u16,
}

pub fn random_arch(rng: &mut StdRng, l: &Limits) -> Architecture {
    let c = rng.random_range(1..=l.channels);
    let (h0, w0) = (rng.random_range(4..=l.side), rng.random_range(4..=l.side));
    let (mut h, mut w) = (h0, w0);
    let mut layers = heapless::Vec::new();
    let act = |rng: &mut StdRng| match rng.random_range(0..3) {
        0 => Activation::Relu,
        // The int8 leaky ReLU takes slopes in [0, 1).
        1 => Activation::LeakyRelu {
            slope: rng.random_range(0.0..0.5),
        },
        _ => Activation::Identity,
    };
    for _ in 0..rng.random_range(1..=3) {
        let k = [rng.random_range(1..=5usize), rng.random_range(1..=5usize)];
        let s = [rng.random_range(1..=3usize), rng.random_range(1..=3usize)];
        let p = [rng.random_range(0..=2usize), rng.random_range(0..=2usize)];
        if h + 2 * p[0] < k[0] || w + 2 * p[1] < k[1] {
            break;
        }
        let out = rng.random_range(1..=l.conv_out);
        layers
            .push(Layer::Conv2d {
                out_channels: out as u16,
                kernel: k.map(|x| x as u16),
                stride: s.map(|x| x as u16),
                padding: p.map(|x| x as u16),
            })
            .unwrap();
        layers.push(Layer::Activation(act(rng))).unwrap();
        h = (h + 2 * p[0] - k[0]) / s[0] + 1;
        w = (w + 2 * p[1] - k[1]) / s[1] + 1;
    }
    layers.push(Layer::Flatten).unwrap();
    for _ in 0..rng.random_range(0..=2) {
        layers
            .push(Layer::Dense {
                out: rng.random_range(1..=l.dense_out),
            })
            .unwrap();
        layers.push(Layer::Activation(act(rng))).unwrap();
    }
    Architecture {
        input: InputShape {
            channels: c as u16,
            height: h0 as u16,
            width: w0 as u16,
        },
        layers,
        heads: Heads {
            latent: Some(rng.random_range(1..=l.latent)),
            policy_actions: rng.random_bool(0.5).then(|| rng.random_range(1..=6)),
            value_outputs: rng.random_bool(0.5).then(|| rng.random_range(1..=2)),
        },
    }
}
