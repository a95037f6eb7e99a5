//! Random 24 x 24 blobs for the tests (the shipped agent is tested on its own).
#![allow(dead_code)]

use cb_core::blob::{Activation, Architecture, Heads, InputShape, Layer};

fn arch(heads: Heads, side: u16) -> Architecture {
    let mut layers = heapless::Vec::new();
    for l in [
        Layer::Conv2d {
            out_channels: 4,
            kernel: [3, 3],
            stride: [2, 2],
            padding: [1, 1],
        },
        Layer::Activation(Activation::Relu),
        Layer::Flatten,
        Layer::Dense { out: 16 },
        Layer::Activation(Activation::Relu),
    ] {
        layers.push(l).unwrap();
    }
    Architecture {
        input: InputShape {
            channels: 1,
            height: side,
            width: side,
        },
        layers,
        heads,
    }
}

pub const POLICY: Heads = Heads {
    latent: None,
    policy_actions: Some(5),
    value_outputs: Some(2),
};
pub const COMPRESSOR: Heads = Heads {
    latent: Some(8),
    policy_actions: None,
    value_outputs: None,
};

/// A random f32 blob with `heads` for frames of `side x side`.
pub fn blob(heads: Heads, side: u16, seed: u64) -> Vec<u8> {
    cb_blob::random::random_blob(arch(heads, side), seed)
        .unwrap()
        .to_bytes()
        .unwrap()
}

/// The same, quantised to int8 on random frames.
pub fn int8_blob(heads: Heads, seed: u64) -> Vec<u8> {
    let owned = cb_blob::random::random_blob(arch(heads, 24), seed).unwrap();
    let calib = cb_blob::random::random_observation(576 * 64, seed);
    cb_blob::quantise::quantise(&owned, &calib)
        .unwrap()
        .to_bytes()
        .unwrap()
}
