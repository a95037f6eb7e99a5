//! The int8 forward pass fuses a leaky ReLU of more than 256 values that
//! directly follows a convolution or a dense layer into the layer's output
//! stage (a table lookup per output). Here each model runs against the same
//! network with an Identity layer between every layer and the activation
//! after it, which keeps every quantisation and lets nothing fuse: the head
//! outputs must be the same, bit for bit, at every kernel level.

use cb_blob::OwnedBlob;
use cb_blob::quantise::quantise;
use cb_blob::random::{random_blob, random_observation, small_compressor, tiny_compressor};
use cb_core::blob::{Activation, Architecture, Layer};
use cb_core::quant::QuantModel;
use cb_core::simd;
use rand::{Rng, SeedableRng, rngs::StdRng};

/// The tiny compressor with its dense layer widened to `out` outputs.
fn wide_dense(out: u32) -> Architecture {
    let mut arch = tiny_compressor();
    for layer in arch.layers.iter_mut() {
        if let Layer::Dense { out: o } = layer {
            *o = out;
        }
    }
    arch
}

/// `arch` with an Identity before every activation layer.
fn unfusable(arch: &Architecture) -> Architecture {
    let mut layers = heapless::Vec::new();
    for layer in &arch.layers {
        if matches!(layer, Layer::Activation(_)) {
            layers
                .push(Layer::Activation(Activation::Identity))
                .unwrap();
        }
        layers.push(*layer).unwrap();
    }
    Architecture {
        input: arch.input,
        layers,
        heads: arch.heads,
    }
}

#[test]
fn a_fused_leaky_relu_gives_the_separate_ones_outputs() {
    let mut rng = StdRng::seed_from_u64(5);
    // The small compressor's three convolutions (6,400, 1,152 and 512
    // outputs) fuse; the tiny one's convolution (36 outputs) and dense layer
    // (8) do not; its dense layer widened to 300 outputs does.
    for (seed, arch) in [
        (1u64, small_compressor()),
        (2, tiny_compressor()),
        (3, wide_dense(300)),
    ] {
        let fused = random_blob(arch.clone(), seed).unwrap();
        let mut tensors = fused.tensors.iter();
        let separate = OwnedBlob::build(unfusable(&arch), fused.preprocess, |_| {
            tensors.next().unwrap().data.clone()
        })
        .unwrap();
        let len = {
            let a = &arch.input;
            usize::from(a.channels) * usize::from(a.height) * usize::from(a.width)
        };
        let calib: Vec<f32> = (0..16)
            .flat_map(|i| random_observation(len, 100 * seed + i))
            .collect();
        let fused = quantise(&fused, &calib).unwrap().to_bytes().unwrap();
        let separate = quantise(&separate, &calib).unwrap().to_bytes().unwrap();
        let fused = QuantModel::from_bytes(&fused).unwrap();
        let separate = QuantModel::from_bytes(&separate).unwrap();
        for _ in 0..4 {
            let raw: Vec<i8> = (0..len).map(|_| rng.random()).collect();
            for level in simd::supported() {
                let mut s1 = vec![0x55i8; fused.scratch_len()];
                let mut s2 = vec![-0x33i8; separate.scratch_len()];
                let a = fused.infer_quantised_at(level, &raw, &mut s1).unwrap();
                let b = separate.infer_quantised_at(level, &raw, &mut s2).unwrap();
                let (a, b) = (a.mu.unwrap(), b.mu.unwrap());
                assert_eq!(a.q, b.q, "mu, {} on {:?}", level.name(), arch.layers);
                assert_eq!(a.params, b.params);
            }
        }
    }
}
