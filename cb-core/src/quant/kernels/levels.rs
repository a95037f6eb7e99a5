//! Random int8 conv and dense layers through the scalar kernels and every
//! SIMD level this machine runs: the int8 outputs must be the same, bit for
//! bit (the scalar kernels are the oracle; their own tests hold them to
//! TFLM's arithmetic).
//!
//! Shapes are drawn so that patch and feature lengths hit every remainder
//! modulo 16 and 32, channel counts are odd as often as even (and now and
//! then wider than the AVX2 path's channel group), with padding, strides,
//! random zero points and per-channel rescales (shrinking, growing,
//! zero), biases near the int32 limits so the accumulators wrap, and inputs
//! and weights pinned at the extremes that would saturate `maddubs`.

extern crate std;

use super::activation::{Fused, LeakyTable, relu};
use super::conv2d::{conv2d, conv2d_at};
use super::dense::{dense, dense_at};
use crate::blob::Requant;
use crate::kernels::conv2d::Conv2dShape;
use crate::quant::fixed::quantize_multiplier;
use crate::quant::linear::{DenseLayout, I32Le, QLinear};
use rand::{Rng, SeedableRng, rngs::StdRng};
use std::format;
use std::string::String;
use std::vec;
use std::vec::Vec;

/// One layer's tensors, owned, in the blob's byte layout.
struct Layer {
    weight: Vec<u8>,
    bias: Vec<u8>,
    multiplier: Vec<u8>,
    shift: Vec<u8>,
    in_zp: i32,
    out_zp: i32,
}

impl Layer {
    fn lin(&self) -> QLinear<'_> {
        QLinear {
            weight: &self.weight,
            bias: I32Le::new(&self.bias),
            multiplier: I32Le::new(&self.multiplier),
            shift: I32Le::new(&self.shift),
            in_zp: self.in_zp,
            out_zp: self.out_zp,
        }
    }
}

fn zero_point(rng: &mut StdRng) -> i32 {
    match rng.random_range(0..8) {
        0 => -128,
        1 => 127,
        2 => 0,
        _ => rng.random_range(-128..=127),
    }
}

/// int8 values: uniform, pinned at the extremes, mostly zero, or constant.
fn int8s(rng: &mut StdRng, n: usize, lo: i8) -> Vec<i8> {
    let mode = rng.random_range(0..6);
    let c = rng.random_range(lo..=127);
    (0..n)
        .map(|_| match mode {
            0 => {
                if rng.random_bool(0.5) {
                    lo
                } else {
                    127
                }
            }
            1 => {
                if rng.random_bool(0.8) {
                    0
                } else {
                    rng.random_range(lo..=127)
                }
            }
            2 => c,
            _ => rng.random_range(lo..=127),
        })
        .collect()
}

/// A layer of `weights` int8 weights (in -127..=127, as the plan requires,
/// unless `allow_min`) and `channels` output channels.
fn layer(rng: &mut StdRng, weights: usize, channels: usize, allow_min: bool) -> Layer {
    let lo = if allow_min { -128 } else { -127 };
    let weight = int8s(rng, weights, lo)
        .into_iter()
        .map(|w| w as u8)
        .collect();
    let (mut bias, mut multiplier, mut shift) = (Vec::new(), Vec::new(), Vec::new());
    let wide_bias = rng.random_bool(0.2);
    for _ in 0..channels {
        let b: i32 = if wide_bias {
            // Near the limits: the accumulators wrap.
            rng.random_range(i32::MIN..=i32::MAX)
        } else {
            rng.random_range(-100_000..=100_000)
        };
        let r = match rng.random_range(0..10) {
            0 => Requant {
                multiplier: 0,
                shift: 0,
            },
            1 => quantize_multiplier(rng.random_range(1.0..200.0)).unwrap(),
            _ => quantize_multiplier(10f64.powf(rng.random_range(-6.0..-1.0))).unwrap(),
        };
        bias.extend_from_slice(&b.to_le_bytes());
        multiplier.extend_from_slice(&r.multiplier.to_le_bytes());
        shift.extend_from_slice(&r.shift.to_le_bytes());
    }
    Layer {
        weight,
        bias,
        multiplier,
        shift,
        in_zp: zero_point(rng),
        out_zp: zero_point(rng),
    }
}

fn random_shape(rng: &mut StdRng) -> Conv2dShape {
    loop {
        let kernel = [rng.random_range(1..=6), rng.random_range(1..=11)];
        let wide = rng.random_bool(0.05);
        let s = Conv2dShape {
            in_c: if wide {
                rng.random_range(1..=2)
            } else {
                rng.random_range(1..=9)
            },
            in_h: rng.random_range(1..=14),
            in_w: rng.random_range(1..=14),
            out_c: if wide {
                rng.random_range(250..=300)
            } else {
                rng.random_range(1..=40)
            },
            kernel,
            stride: [rng.random_range(1..=3), rng.random_range(1..=3)],
            padding: [rng.random_range(0..=3), rng.random_range(0..=3)],
        };
        if s.out_hw().is_some() && (!wide || s.patch_len().unwrap() <= 40) {
            return s;
        }
    }
}

/// The floor of a ReLU fused into a layer with output zero point `zp`
/// (what the forward pass passes), clamped into int8.
fn fused_floor(zp: i32) -> i8 {
    zp.clamp(-128, 127) as i8
}

/// A leaky ReLU's table on a layer's output zero point (slope 0.2, the
/// novelty demo's), as the plan builds it for a fused leaky ReLU.
fn fused_table(l: &Layer) -> LeakyTable {
    let identity = quantize_multiplier(0.8).unwrap();
    let alpha = quantize_multiplier(0.8 * 0.2).unwrap();
    LeakyTable::new(l.out_zp, (l.out_zp / 2).clamp(-128, 127), identity, alpha)
}

/// Every level against the scalar kernel on one conv layer, without an
/// activation, with a fused ReLU's floor and with a fused leaky ReLU's
/// table (against the scalar kernel, then [`relu`] or the table).
fn check_conv(s: &Conv2dShape, l: &Layer, x: &[i8], what: &str) {
    let n = s.out_c * s.positions().unwrap();
    let mut col = vec![0i8; s.patch_len().unwrap()];
    let mut want = vec![0i8; n];
    conv2d(s, &l.lin(), x, &mut col, &mut want).unwrap();
    let floor = fused_floor(l.out_zp);
    let mut raised = want.clone();
    relu(&mut raised, i32::from(floor));
    let table = fused_table(l);
    let mut leaky = want.clone();
    table.apply(&mut leaky);
    for level in crate::simd::supported() {
        for (act, want, name) in [
            (Fused::Floor(i8::MIN), &want, "none"),
            (Fused::Floor(floor), &raised, "floor"),
            (Fused::Table(&table), &leaky, "leaky table"),
        ] {
            let mut got = vec![0x55i8; n];
            conv2d_at(level, s, &l.lin(), x, &mut col, &mut got, act).unwrap();
            assert_eq!(&got, want, "{} {what}, {name}: {s:?}", level.name());
        }
    }
}

/// Every level against the scalar kernel on one dense layer, as
/// [`check_conv`] does: without an activation, with a fused ReLU's floor and
/// with a fused leaky ReLU's table.
fn check_dense(inputs: usize, outputs: usize, l: &Layer, x: &[i8], what: &str) {
    let mut want = vec![0i8; outputs];
    dense(&l.lin(), x, outputs, &mut want).unwrap();
    let floor = fused_floor(l.out_zp);
    let mut raised = want.clone();
    relu(&mut raised, i32::from(floor));
    let table = fused_table(l);
    let mut leaky = want.clone();
    table.apply(&mut leaky);
    for level in crate::simd::supported() {
        for (act, want, name) in [
            (Fused::Floor(i8::MIN), &want, "none"),
            (Fused::Floor(floor), &raised, "floor"),
            (Fused::Table(&table), &leaky, "leaky table"),
        ] {
            let mut got = vec![0x55i8; outputs];
            dense_at(
                level,
                DenseLayout::OutIn,
                &l.lin(),
                x,
                outputs,
                &mut got,
                act,
            )
            .unwrap();
            assert_eq!(
                &got,
                want,
                "{} {what}, {name}: {inputs} x {outputs}",
                level.name()
            );
        }
    }
}

#[test]
fn random_conv_layers_are_bit_identical_at_every_level() {
    let mut rng = StdRng::seed_from_u64(13);
    let mut remainders = [false; 32];
    for case in 0..800 {
        let s = random_shape(&mut rng);
        let k = s.patch_len().unwrap();
        remainders[k % 32] = true;
        let l = layer(&mut rng, s.out_c * k, s.out_c, false);
        let x = int8s(&mut rng, s.in_c * s.in_h * s.in_w, -128);
        check_conv(&s, &l, &x, &format!("case {case}"));
    }
    let missed: String = (0..32)
        .filter(|&r| !remainders[r])
        .map(|r| format!(" {r}"))
        .collect();
    assert!(missed.is_empty(), "patch lengths never = {missed} (mod 32)");
}

#[test]
fn patches_past_the_vnni_buffer_and_odd_channel_counts_match() {
    // k = 37 * 6 * 5 = 1110 > 1024 (the VNNI path hands it to the AVX2
    // one), then 1024 exactly, with 5 and 7 output channels (partial
    // blocks of four) and 9 and 16 positions; and k = 1008, whose last rows
    // run past the weights when read 1,024 bytes at a time (a padded copy).
    let mut rng = StdRng::seed_from_u64(77);
    for (in_c, kernel, out_c) in [(37, [6, 5], 5), (64, [4, 4], 7), (63, [4, 4], 6)] {
        let s = Conv2dShape {
            in_c,
            in_h: 8,
            in_w: 7,
            out_c,
            kernel,
            stride: [2, 1],
            padding: [1, 0],
        };
        let k = s.patch_len().unwrap();
        let l = layer(&mut rng, out_c * k, out_c, false);
        let x = int8s(&mut rng, s.in_c * s.in_h * s.in_w, -128);
        check_conv(&s, &l, &x, &format!("k {k}"));
    }
}

#[test]
fn zero_points_outside_int8_and_minus_128_weights_match() {
    // The scalar kernels take any int32 zero point (the VNNI and AVX2
    // dense paths fold it into the bias; the DSP one hands it to the scalar
    // kernel), and the padding taps then hold the clamped zero point, not
    // the zero point.
    let mut rng = StdRng::seed_from_u64(99);
    for (case, zp) in [128, 300, -1000, -129, 1 << 20].into_iter().enumerate() {
        let s = Conv2dShape {
            in_c: 3,
            in_h: 9,
            in_w: 8,
            out_c: 9,
            kernel: [3, 4],
            stride: [1, 2],
            padding: [2, 1],
        };
        let k = s.patch_len().unwrap();
        let mut l = layer(&mut rng, s.out_c * k, s.out_c, true);
        l.in_zp = zp;
        let x = int8s(&mut rng, s.in_c * s.in_h * s.in_w, -128);
        check_conv(&s, &l, &x, &format!("zp {zp}"));
        let (inputs, outputs) = (37 + case, 70);
        let mut d = layer(&mut rng, inputs * outputs, outputs, true);
        d.in_zp = zp;
        // -128 weights in the last output's row (the AVX2 path finds them
        // after writing the other groups' outputs, then runs the scalar
        // kernel).
        let last = d.weight.len() - 1;
        d.weight[last] = 0x80;
        d.weight[last - 1] = 0x80;
        let x = int8s(&mut rng, inputs, -128);
        check_dense(inputs, outputs, &d, &x, &format!("zp {zp}"));
    }
}

#[test]
fn random_dense_layers_are_bit_identical_at_every_level() {
    let mut rng = StdRng::seed_from_u64(1313);
    for case in 0..400 {
        let inputs = match case % 4 {
            0 => rng.random_range(0..=8),
            _ => rng.random_range(0..=400),
        };
        let outputs = match case % 3 {
            0 => rng.random_range(1..=17),
            1 => rng.random_range(1..=70),
            _ => rng.random_range(60..=150),
        };
        let l = layer(&mut rng, inputs * outputs, outputs, false);
        let x = int8s(&mut rng, inputs, -128);
        check_dense(inputs, outputs, &l, &x, &format!("case {case}"));
    }
}

#[test]
fn dense_layers_at_and_past_the_simd_buffers_match() {
    // 1,024 whole inputs fill the DSP path's expansion buffer and 1,028
    // exceed it; 4,096 fill the VNNI path's copy and 4,100 exceed it (the
    // layers it declines run the AVX2 or the scalar kernel).
    let mut rng = StdRng::seed_from_u64(4100);
    for (inputs, outputs) in [(1024, 3), (1030, 5), (4096, 2), (4100, 3)] {
        let l = layer(&mut rng, inputs * outputs, outputs, false);
        let x = int8s(&mut rng, inputs, -128);
        check_dense(inputs, outputs, &l, &x, &format!("{inputs} inputs"));
    }
}

#[test]
fn the_extremes_maddubs_would_saturate_on_are_exact() {
    // Every input -128 (|x| = 128) against weights all -127 or all 127:
    // pairs of products of 2 * 128 * 127 = 32512, the int16 limit minus 255.
    for (w, zp) in [(-127i8, -128), (127, -128), (-127, 127), (127, 0)] {
        let s = Conv2dShape {
            in_c: 5,
            in_h: 7,
            in_w: 7,
            out_c: 3,
            kernel: [5, 5],
            stride: [1, 1],
            padding: [1, 1],
        };
        let k = s.patch_len().unwrap();
        let mut rng = StdRng::seed_from_u64(7);
        let mut l = layer(&mut rng, s.out_c * k, s.out_c, false);
        l.weight = vec![w as u8; s.out_c * k];
        l.in_zp = zp;
        for x in [-128i8, 127] {
            let input = vec![x; s.in_c * s.in_h * s.in_w];
            check_conv(&s, &l, &input, &format!("w {w} x {x} zp {zp}"));
            let mut d = layer(&mut rng, 300 * 40, 40, false);
            d.weight = vec![w as u8; 300 * 40];
            d.in_zp = zp;
            check_dense(300, 40, &d, &vec![x; 300], &format!("w {w} x {x} zp {zp}"));
        }
    }
}

#[test]
fn a_weight_of_minus_128_still_matches_the_scalar_kernel() {
    // The plan rejects such weights; the AVX2 conv and dense paths fall
    // back to the scalar kernel on them (they cannot negate -128), the
    // others are exact.
    let mut rng = StdRng::seed_from_u64(128);
    for case in 0..50 {
        let s = random_shape(&mut rng);
        let k = s.patch_len().unwrap();
        let mut l = layer(&mut rng, s.out_c * k, s.out_c, true);
        let at = rng.random_range(0..l.weight.len());
        l.weight[at] = 0x80;
        let x = int8s(&mut rng, s.in_c * s.in_h * s.in_w, -128);
        check_conv(&s, &l, &x, &format!("case {case}"));
        let (inputs, outputs) = (rng.random_range(1..=100), rng.random_range(1..=70));
        let mut d = layer(&mut rng, inputs * outputs, outputs, true);
        d.weight[0] = 0x80;
        let x = int8s(&mut rng, inputs, -128);
        check_dense(inputs, outputs, &d, &x, &format!("case {case}"));
    }
}

#[test]
fn every_level_this_machine_has_is_tested() {
    // On an AVX2 machine the tests above compare two levels, not one, on
    // one with one encoding of VNNI three, and on one with both four.
    use crate::simd::{Level, has};
    let levels: std::vec::Vec<Level> = crate::simd::supported().collect();
    let mut want = std::vec![Level::Portable];
    match crate::simd::detected() {
        Level::Neon => want.push(Level::Neon),
        Level::Portable => {}
        top => {
            want.push(Level::Avx2Fma);
            if top == Level::Avx512Vnni && has(Level::AvxVnni) {
                want.push(Level::AvxVnni);
            }
            if top != Level::Avx2Fma {
                want.push(top);
            }
        }
    }
    assert_eq!(levels, want);
}
