//! The int8 cases of TensorFlow Lite Micro's own kernel tests, run through
//! cb-core's int8 conv2d, dense and leaky ReLU kernels, bit for bit.
//!
//! # Source and licence
//!
//! Ported from TensorFlow Lite Micro, <https://github.com/tensorflow/tflite-micro>,
//! commit `90b983c2b3f1480642e040bbd2ddb37b998f3424` ("test(compression): run
//! integration tests without compression flag (#3673)"):
//!
//! - `tensorflow/lite/micro/kernels/conv_test.cc`, `conv_test_common.cc`,
//!   `conv_test.h` (Copyright 2024 The TensorFlow Authors)
//! - `tensorflow/lite/micro/kernels/testdata/conv_test_data.cc` (Copyright 2021)
//! - `tensorflow/lite/micro/kernels/fully_connected_test.cc` (Copyright 2025)
//! - `tensorflow/lite/micro/kernels/leaky_relu_test.cc` (Copyright 2020)
//! - the quantisation helpers they call, `tensorflow/lite/micro/test_helpers.{h,cc}`
//!   (Copyright 2025) and `tensorflow/lite/micro/micro_utils.{h,cc}` (Copyright
//!   2019), and the Prepare-time arithmetic of the kernels
//!   (`tensorflow/lite/kernels/kernel_util.cc`, `kernels/padding.h`,
//!   `micro/kernels/fully_connected_common.cc`, `micro/kernels/leaky_relu_common.cc`).
//!
//! Those files are licensed under the Apache License, Version 2.0
//! (<http://www.apache.org/licenses/LICENSE-2.0>); the test data, shapes,
//! quantisation parameters and expected values below are taken from them, and
//! the helpers here are Rust transcriptions of theirs. This file is part of
//! cb-core (MIT OR Apache-2.0).
//!
//! # What each case checks
//!
//! Every case builds the int8 tensors exactly as its TFLM test does (the
//! helpers below reproduce `Quantize`, `SymmetricQuantize`,
//! `SymmetricPerChannelQuantize`, `SignedSymmetricPerChannelQuantize`, the bias
//! helpers, and the multipliers each kernel's Prepare derives, all with TFLM's
//! f32/f64 evaluation order), checks that they are the same bytes TFLM builds
//! (a fingerprint, see below), runs them through cb-core, and asserts:
//!
//! 1. **bit for bit** equality with `tflm`, the int8 output of TFLM's own
//!    reference kernel on those tensors (`reference_integer_ops::ConvPerChannel`,
//!    `FullyConnected`, `FullyConnectedPerChannel`,
//!    `reference_ops::QuantizeLeakyRelu`); and
//! 2. the TFLM test's own assertion against its golden values with its own
//!    tolerance (`EXPECT_NEAR`: 1 int8 step for most conv and per-channel dense
//!    cases, exact for the per-tensor dense cases; on dequantised values for
//!    leaky ReLU).
//!
//! The TFLM tests compare with a tolerance, so their goldens do not pin every
//! bit; `tflm` does. It and `fingerprint` come from `tflm_oracle/oracle.cc`,
//! which `tflm_oracle/run.sh` compiles against the TFLM sources at that commit
//! (and gemmlowp at 719139ce, the revision TFLM's Makefile downloads): it
//! quantises each case with TFLM's helpers, runs TFLM's Prepare arithmetic
//! (`PopulateConvolutionQuantizationParams`, `GetQuantizedConvolutionMultipler`,
//! `CalculateActivationRangeQuantized`, `ComputePaddingHeightWidth`,
//! `QuantizeMultiplier`) and the reference kernel, and prints the output.
//! Where `tflm` differs from the quantised golden (by the 1 step the TFLM test
//! allows) it is noted at the case.
//!
//! `fingerprint` is the 64-bit FNV-1a hash of the case's int8 input, int8
//! weights (TFLM layout: NHWC input, OHWI filter, `[out, in]` dense weights),
//! int32 bias (little-endian; nothing for a null bias) and per-channel
//! multipliers and shifts (little-endian i32), in that order; for leaky ReLU, of
//! the input and then identity multiplier, identity shift, alpha multiplier,
//! alpha shift.
//!
//! # How the kernels are driven
//!
//! cb-core's kernels are private, so each case is a one-layer int8 blob
//! ([`cb_blob::quantise::QuantBlob`] with explicit tensors) run with
//! [`QuantModel::infer_quantised`]: the layer under test in the trunk, then
//! Flatten, then a value head that is the identity (weight 1 on the diagonal,
//! bias 0, rescale 1.0 = multiplier 2^30 with shift 1, input and output zero
//! points equal), which returns the layer's int8 output unchanged:
//! `mbqm(q - zp, 1.0) + zp = q`. Dense cases also run with the layer as the
//! value head itself. Layouts are converted (NHWC -> CHW, OHWI -> OIHW;
//! dense weights stay `[out, in]`) and a batch is run one sample at a time.
//!
//! Every case runs at every kernel level this machine supports
//! ([`QuantModel::infer_quantised_at`] with each of
//! `cb_core::simd::supported()`: the scalar kernels, then the AVX2 ones and
//! the VNNI ones, AVX-VNNI and AVX-512 VNNI, where the CPU has them), and every level must give
//! the same bytes.
//!
//! # Ported: 18 TFLM test cases
//!
//! conv_test.cc (8): SimpleTestQuantizedPerChannel, SimpleTestQuantized4bitPerChannel,
//! SimpleTestQuantizedPerChannelCompressed, SimpleTestQuantizedPerChannelRelu6,
//! Kernel1x1QuantizedPerChannel, Kernel1x1QuantizedPerChannelRelu6,
//! BroadcastPerLayerQuantizationToPerChannelShouldMatchGolden,
//! Int8Filter1x3x3x1ShouldMatchGoldenOddInputPaddingSame.
//!
//! fully_connected_test.cc (8): SimpleTestQuantizedInt8,
//! SimpleTestQuantizedInt8Compressed, SimpleTestQuantizedPerChannelInt8,
//! SimpleTest4DInputQuantizedInt8, SimpleTestQuantizedInt8Relu,
//! Representative1x64Input1x16OutputQuantizedInt8, SimpleTestQuantizedInt8NullBias,
//! SimpleTestQuantizedInt4Weights.
//!
//! leaky_relu_test.cc (2): QuantizedActivationsOpTestLeakyReluInt8_1,
//! QuantizedActivationsOpTestLeakyReluInt8_2.
//!
//! Two more tests check skip reasons below: `skipped_geometries_are_not_expressible`
//! and `a_weight_of_minus_128_is_rejected`.
//!
//! Equivalences used (from TFLM's kernel code; where a value decides one, the
//! case asserts it):
//! - int4 weights: TFLM packs them two per byte and unpacks them to int8
//!   (`UnpackDenseInt4IntoInt8`, conv.cc / fully_connected.cc Eval) before the
//!   same int8 kernel, so the case is the int8 kernel on int4-range values.
//! - compressed (`USE_TFLM_COMPRESSION`) cases: the LUT-compressed weights and
//!   biases are decompressed here (MSB-first bit-packed indices into per-channel
//!   value tables, as `DecompressionState` reads them) before the int8 kernel.
//! - a null bias adds nothing to the accumulator (`if (bias_data)`): cb-core
//!   gets an all-zero bias.
//! - a fused ReLU6 whose quantised range is the whole int8 range, and a fused
//!   ReLU whose floor is the output zero point, are cb-core's no activation and
//!   ReLU (which clamps at the zero point).
//! - TFLM's SAME padding is cb-core's symmetric padding when its offset is 0,
//!   and TFLM's skipped out-of-image taps are cb-core's padding taps, which
//!   read the input zero point and so add nothing.
//!
//! # Skipped, and why
//!
//! conv_test.cc:
//! - SimpleTestFloat, SimpleTestFloatCompressed, InputAndFilterSameWidthHeight:
//!   f32, not int8.
//! - SimpleTestQuantized16x8PerChannel64bBias, ...32bBias, their Compressed
//!   variants, SimpleTestQuantized16x8PerChannelRelu664bBias, ...Relu632bBias,
//!   Kernel1x1Quantized16x8PerChannelRelu6: int16 activations (cb-core is int8).
//! - InputOutputDifferentTypeIsError, HybridModeIsError,
//!   FilterDimsNotMatchingAffineQuantization: they test that TFLM's Prepare
//!   rejects inconsistent tensor types or quantisation metadata; no int8 output
//!   is computed, and a cb-core blob has no per-tensor type or scale-array
//!   metadata to get wrong in that way.
//! - SimpleTestDilatedQuantizedPerChannel: dilation 3 x 2; cb-core's Conv2d has
//!   no dilation.
//! - Int8Filter1x3x3x1ShouldMatchGoldenEvenInputPaddingSame: SAME padding of a
//!   3x3 stride-2 filter on 4x4 pads 0 before and 1 after (offset 1);
//!   cb-core's padding is symmetric. (Asserted in
//!   `skipped_geometries_are_not_expressible`.)
//! - Int8Filter8x3x3x3PerChannelScaleRelu6ShouldMatchGolden: VALID padding
//!   gives a 15x15 output for 32x32 input, but the test's output tensor is
//!   16x16 and TFLM's kernel loops over the output tensor, so the last row and
//!   column read past the input (padding 0 before, 1 after); not expressible
//!   either. (Asserted there too.)
//! - Int8Input32x1Filter32x32ShouldMatchGolden: its filter
//!   `(i * 25) % 256 - 128` holds four weights of -128; cb-core's loader
//!   rejects int8 weights outside TFLite's symmetric [-127, 127] by design.
//!   (Asserted in `a_weight_of_minus_128_is_rejected`.)
//!
//! fully_connected_test.cc: SimpleTest, SimpleTestCompressed,
//! SimpleTestNullBias, SimpleTest4DInput, Representative1x64Input1x16Output
//! (f32); SimpleTestQuantizedInt16, SimpleTestQuantizedInt16Compressed,
//! SimpleTestPerChannelQuantizedInt16 (int16).
//!
//! leaky_relu_test.cc: QuantizedActivationsOpTestLeakyReluInt16_1, ..._2
//! (int16); FloatActivationsOpTestLeakyRelu (f32).

// The scales are TFLM's f32 literals, copied digit for digit (`0.00392120517f`):
// written shorter they could round to a different f32.
#![allow(clippy::excessive_precision)]

use cb_blob::quantise::{QuantBlob, RawTensor};
use cb_core::Error;
use cb_core::blob::{
    ActQuant, Activation, Architecture, Heads, HeadsQuant, InputShape, Layer, LayerQuant,
    MAX_LAYERS, Preprocess, QParams, QuantSpec, Requant,
};
use cb_core::quant::QuantModel;
use cb_core::quant::fixed::quantize_multiplier;

// ---------------------------------------------------------------------------
// TFLM's quantisation helpers (micro_utils.h / test_helpers.h), in f32 as TFLM
// evaluates them.
// ---------------------------------------------------------------------------

/// `Quantize` / `FloatToQuantizedType<int8_t>`: `round(value / scale) +
/// zero_point` (f32 division, ties away from zero), clamped to int8.
fn quantize(values: &[f32], scale: f32, zero_point: i32) -> Vec<i8> {
    values
        .iter()
        .map(|&v| ((v / scale).round() as i32 + zero_point).clamp(-128, 127) as i8)
        .collect()
}

/// `SymmetricQuantize` / `FloatToSymmetricQuantizedType<int32_t>`:
/// `round(value / scale)` clamped to `[i32::MIN + 1, i32::MAX]`.
fn symmetric_quantize_i32(values: &[f32], scale: f32) -> Vec<i32> {
    values.iter().map(|&v| symmetric_i32(v, scale)).collect()
}

fn symmetric_i32(v: f32, scale: f32) -> i32 {
    ((v / scale).round() as i64).clamp(i64::from(i32::MIN) + 1, i64::from(i32::MAX)) as i32
}

fn symmetric_i8(v: f32, scale: f32) -> i8 {
    ((v / scale).round() as i64).clamp(-127, 127) as i8
}

/// `SymmetricPerChannelQuantize` along dimension 0 (one scale per run of
/// `len / channels` elements), with `FloatToSymmetricQuantizedType` `q`.
fn symmetric_per_channel<T>(values: &[f32], scales: &[f32], q: impl Fn(f32, f32) -> T) -> Vec<T> {
    let per = values.len() / scales.len();
    values
        .iter()
        .enumerate()
        .map(|(i, &v)| q(v, scales[i / per]))
        .collect()
}

/// `SignedSymmetricPerChannelQuantize` along dimension 0 (what
/// `CreateSymmetricPerChannelQuantizedTensor` calls): per channel
/// `scale = fmaxf(fabs(min), fabs(max)) / qmax` with min and max starting at 0,
/// `q = clamp(roundf(w / scale), qmin + 1, qmax)`. `qmin, qmax` is -128, 127 for
/// int8 and -8, 7 for int4. Returns the values and the scales.
fn signed_symmetric_per_channel(
    values: &[f32],
    channels: usize,
    [qmin, qmax]: [i32; 2],
) -> (Vec<i8>, Vec<f32>) {
    let per = values.len() / channels;
    let scales: Vec<f32> = values
        .chunks(per)
        .map(|c| {
            let (min, max) = c
                .iter()
                .fold((0.0f32, 0.0f32), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            min.abs().max(max.abs()) / qmax as f32
        })
        .collect();
    let q = values
        .iter()
        .enumerate()
        .map(|(i, &v)| ((v / scales[i / per]).round() as i32).clamp(qmin + 1, qmax) as i8)
        .collect();
    (q, scales)
}

/// `CreatePerChannelQuantizedBiasTensor`: scale `input_scale * weight_scale[c]`
/// (f32 product), then `SymmetricPerChannelQuantize`.
fn per_channel_bias(bias: &[f32], input_scale: f32, weight_scales: &[f32]) -> Vec<i32> {
    let scales: Vec<f32> = weight_scales.iter().map(|&s| input_scale * s).collect();
    symmetric_per_channel(bias, &scales, symmetric_i32)
}

/// `Dequantize`: `(q - zero_point) * scale`.
fn dequantize(q: i8, p: QParams) -> f32 {
    (i32::from(q) - p.zero_point) as f32 * p.scale
}

// ---------------------------------------------------------------------------
// The kernels' Prepare-time arithmetic.
// ---------------------------------------------------------------------------

/// TFLM's `QuantizeMultiplier`, which cb-core's [`quantize_multiplier`]
/// reproduces (the fingerprints check the result against TFLM's).
fn requant(m: f64) -> Requant {
    quantize_multiplier(m).unwrap()
}

/// `PopulateConvolutionQuantizationParams` (conv, any filter) and
/// `CalculateOpDataFullyConnected` per channel: `double(input_scale) *
/// double(filter_scale) / double(output_scale)`, per channel (a per-tensor
/// scale broadcast to every channel).
fn per_channel_requant(input_scale: f32, filter_scales: &[f32], output_scale: f32) -> Vec<Requant> {
    filter_scales
        .iter()
        .map(|&s| requant(f64::from(input_scale) * f64::from(s) / f64::from(output_scale)))
        .collect()
}

/// `GetQuantizedConvolutionMultipler` (per-tensor fully connected):
/// `double(input_scale * filter_scale) / double(output_scale)` (the product in
/// f32), the same for every output.
fn per_tensor_fc_requant(
    input_scale: f32,
    filter_scale: f32,
    output_scale: f32,
    outputs: usize,
) -> Vec<Requant> {
    let m = f64::from(input_scale * filter_scale) / f64::from(output_scale);
    vec![requant(m); outputs]
}

/// A kernel's fused activation.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fused {
    None,
    Relu,
    Relu6,
}

/// `CalculateActivationRangeQuantized` for an int8 output: the `Quantize`
/// helper of kernel_util.cc is `zero_point + round(f / scale)` in f32.
fn activation_range(fused: Fused, out: QParams) -> [i32; 2] {
    let q = |f: f32| out.zero_point + (f / out.scale).round() as i32;
    match fused {
        Fused::None => [-128, 127],
        Fused::Relu => [q(0.0).max(-128), 127],
        Fused::Relu6 => [q(0.0).max(-128), q(6.0).min(127)],
    }
}

/// What cb-core runs for `fused`: TFLM's fused ReLU clamps to
/// `[max(-128, zero_point), 127]`, which is cb-core's ReLU (a clamp at the zero
/// point); a fused ReLU6 is expressible only when its range is all of int8,
/// and then it does nothing.
fn cb_activation(fused: Fused, out: QParams) -> Option<Activation> {
    let range = activation_range(fused, out);
    match fused {
        Fused::None => None,
        Fused::Relu if range == [out.zero_point, 127] => Some(Activation::Relu),
        Fused::Relu6 if range == [-128, 127] => None,
        _ => panic!("{fused:?} with range {range:?} is not a cb-core layer"),
    }
}

/// TFLM's padding (`ComputePaddingHeightWidth` for one axis, dilation 1):
/// output size, padding before, and the extra padding after (`offset`).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Padding {
    Valid,
    Same,
}

fn tflm_padding(p: Padding, input: usize, kernel: usize, stride: usize) -> [usize; 3] {
    let out = match p {
        Padding::Same => input.div_ceil(stride),
        Padding::Valid => (input + stride - kernel) / stride,
    };
    let total = ((out - 1) * stride + kernel).saturating_sub(input);
    [out, total / 2, total % 2]
}

// ---------------------------------------------------------------------------
// Fingerprint (64-bit FNV-1a).
// ---------------------------------------------------------------------------

struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }

    fn bytes(mut self, b: impl IntoIterator<Item = u8>) -> Self {
        for x in b {
            self.0 ^= u64::from(x);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
        self
    }

    fn i8s(self, v: &[i8]) -> Self {
        self.bytes(v.iter().map(|&x| x as u8))
    }

    fn i32s(self, v: &[i32]) -> Self {
        self.bytes(v.iter().flat_map(|x| x.to_le_bytes()))
    }

    fn requants(self, r: &[Requant]) -> Self {
        let m: Vec<i32> = r.iter().map(|r| r.multiplier).collect();
        let s: Vec<i32> = r.iter().map(|r| r.shift).collect();
        self.i32s(&m).i32s(&s)
    }
}

// ---------------------------------------------------------------------------
// One-layer cb-core models.
// ---------------------------------------------------------------------------

/// int8 weights, int32 biases and per-channel rescales of a conv or dense
/// layer or head, in cb-core's layout.
struct Linear {
    shape: Vec<usize>,
    weight: Vec<i8>,
    bias: Vec<i32>,
    requant: Vec<Requant>,
}

impl Linear {
    fn push(&self, prefix: &str, out: &mut Vec<RawTensor>) {
        let i32s = |v: &mut dyn Iterator<Item = i32>| v.flat_map(i32::to_le_bytes).collect();
        let n = self.bias.len();
        out.push(RawTensor {
            name: format!("{prefix}.weight"),
            shape: self.shape.clone(),
            bytes: self.weight.iter().map(|&w| w as u8).collect(),
        });
        for (name, bytes) in [
            ("bias", i32s(&mut self.bias.iter().copied())),
            (
                "multiplier",
                i32s(&mut self.requant.iter().map(|r| r.multiplier)),
            ),
            ("shift", i32s(&mut self.requant.iter().map(|r| r.shift))),
        ] {
            out.push(RawTensor {
                name: format!("{prefix}.{name}"),
                shape: vec![n],
                bytes,
            });
        }
    }

    /// The `n x n` identity head: `requant(1.0 * (q - zp)) + zp = q`.
    fn identity(n: usize) -> Self {
        let one = requant(1.0);
        assert_eq!(
            one,
            Requant {
                multiplier: 1 << 30,
                shift: 1
            }
        );
        Linear {
            shape: vec![n, n],
            weight: (0..n * n).map(|i| i8::from(i % (n + 1) == 0)).collect(),
            bias: vec![0; n],
            requant: vec![one; n],
        }
    }
}

/// A trunk layer, its output quantisation and its tensors (conv and dense).
struct Step {
    layer: Layer,
    output: QParams,
    act: ActQuant,
    linear: Option<Linear>,
}

impl Step {
    /// A layer that keeps its input's quantisation (Flatten, ReLU).
    fn keep(layer: Layer, q: QParams) -> Self {
        Step {
            layer,
            output: q,
            act: ActQuant::None,
            linear: None,
        }
    }
}

/// A blob of `steps` on a `[c, h, w]` input quantised with `input_q`, with a
/// value head of `features` outputs: `head` with its output quantisation, or
/// the identity on the trunk's output quantisation.
fn blob(
    chw: [usize; 3],
    input_q: QParams,
    steps: Vec<Step>,
    features: usize,
    head: Option<(Linear, QParams)>,
) -> Vec<u8> {
    quant_blob(chw, input_q, steps, features, head)
        .to_bytes()
        .unwrap()
}

/// [`blob`] before encoding.
fn quant_blob(
    [c, h, w]: [usize; 3],
    input_q: QParams,
    steps: Vec<Step>,
    features: usize,
    head: Option<(Linear, QParams)>,
) -> QuantBlob {
    let len = c * h * w;
    let f32s = |v: f32| (0..len).flat_map(|_| v.to_le_bytes()).collect();
    let mut tensors = vec![
        RawTensor {
            name: "input.mean".into(),
            shape: vec![c, h, w],
            bytes: f32s(0.0),
        },
        RawTensor {
            name: "input.std".into(),
            shape: vec![c, h, w],
            bytes: f32s(1.0),
        },
    ];
    let mut layers = heapless::Vec::<Layer, MAX_LAYERS>::new();
    let mut quant = heapless::Vec::new();
    let mut last = input_q;
    for (i, s) in steps.iter().enumerate() {
        if let Some(l) = &s.linear {
            l.push(&format!("layers.{i}"), &mut tensors);
        }
        layers.push(s.layer).unwrap();
        quant
            .push(LayerQuant {
                output: s.output,
                act: s.act,
            })
            .unwrap();
        last = s.output;
    }
    let (head, head_q) = head.unwrap_or_else(|| (Linear::identity(features), last));
    assert_eq!(head.bias.len(), features);
    head.push("value", &mut tensors);
    let dim = |d: usize| u16::try_from(d).unwrap();
    QuantBlob {
        architecture: Architecture {
            input: InputShape {
                channels: dim(c),
                height: dim(h),
                width: dim(w),
            },
            layers,
            heads: Heads {
                latent: None,
                policy_actions: None,
                value_outputs: Some(dim(features)),
            },
        },
        preprocess: Preprocess::default(),
        spec: QuantSpec {
            input: input_q,
            layers: quant,
            heads: HeadsQuant {
                mu: None,
                sigma: None,
                policy: None,
                value: Some(head_q),
            },
        },
        tensors,
    }
}

/// The value head's int8 output for an int8 input, at every kernel level
/// this machine runs (the scalar kernels first); every level must give the
/// same bytes, and those are returned, so each case below checks every
/// level.
fn run(bytes: &[u8], input: &[i8]) -> Vec<i8> {
    let model = QuantModel::from_bytes(bytes).unwrap();
    let mut got: Option<Vec<i8>> = None;
    for level in cb_core::simd::supported() {
        let mut scratch = vec![0i8; model.scratch_len()];
        let out = model
            .infer_quantised_at(level, input, &mut scratch)
            .unwrap();
        let q = out.values.unwrap().q.to_vec();
        match &got {
            None => got = Some(q),
            Some(first) => assert_eq!(&q, first, "{} vs the scalar kernels", level.name()),
        }
    }
    got.unwrap()
}

/// The two assertions of every case: bit for bit against TFLM's reference
/// kernel, and the TFLM test's own tolerance against its golden values.
fn check(got: &[i8], tflm: &[i8], golden: &[i8], tolerance: i32) {
    assert_eq!(got, tflm, "cb-core vs TFLM's reference kernel");
    assert_eq!(got.len(), golden.len());
    for (i, (&g, &e)) in got.iter().zip(golden).enumerate() {
        assert!(
            (i32::from(g) - i32::from(e)).abs() <= tolerance,
            "element {i}: {g} vs golden {e} (tolerance {tolerance})"
        );
    }
}

// ---------------------------------------------------------------------------
// Conv2D.
// ---------------------------------------------------------------------------

/// One int8 conv case in TFLM's terms (NHWC input, OHWI filter).
struct ConvCase {
    batch: usize,
    /// Input height, width, channels.
    in_hwc: [usize; 3],
    out_c: usize,
    kernel: [usize; 2],
    stride: usize,
    padding: Padding,
    /// The test's output tensor height and width.
    out_hw: [usize; 2],
    input: Vec<i8>,
    filter: Vec<i8>,
    bias: Vec<i32>,
    requant: Vec<Requant>,
    input_q: QParams,
    output_q: QParams,
    fused: Fused,
}

impl ConvCase {
    fn fingerprint(&self) -> u64 {
        Fnv::new()
            .i8s(&self.input)
            .i8s(&self.filter)
            .i32s(&self.bias)
            .requants(&self.requant)
            .0
    }

    /// The one-conv model (conv, activation, Flatten, identity head).
    fn model(&self) -> QuantBlob {
        let [h, w, c] = self.in_hwc;
        let [kh, kw] = self.kernel;
        let [oh, ow] = self.out_hw;
        let oc = self.out_c;
        let mut pad = [0; 2];
        for (axis, (&len, &k)) in [h, w].iter().zip(&self.kernel).enumerate() {
            let [out, before, after] = tflm_padding(self.padding, len, k, self.stride);
            assert_eq!(out, self.out_hw[axis], "TFLM's output size is the tensor's");
            assert_eq!(after, 0, "TFLM's padding is symmetric");
            pad[axis] = before;
        }
        // OHWI -> OIHW.
        let mut weight = vec![0i8; self.filter.len()];
        for o in 0..oc {
            for y in 0..kh {
                for x in 0..kw {
                    for i in 0..c {
                        weight[((o * c + i) * kh + y) * kw + x] =
                            self.filter[((o * kh + y) * kw + x) * c + i];
                    }
                }
            }
        }
        let mut steps = vec![Step {
            layer: Layer::Conv2d {
                out_channels: oc as u16,
                kernel: [kh as u16, kw as u16],
                stride: [self.stride as u16; 2],
                padding: [pad[0] as u16, pad[1] as u16],
            },
            output: self.output_q,
            act: ActQuant::None,
            linear: Some(Linear {
                shape: vec![oc, c, kh, kw],
                weight,
                bias: self.bias.clone(),
                requant: self.requant.clone(),
            }),
        }];
        if let Some(a) = cb_activation(self.fused, self.output_q) {
            steps.push(Step::keep(Layer::Activation(a), self.output_q));
        }
        steps.push(Step::keep(Layer::Flatten, self.output_q));
        quant_blob([c, h, w], self.input_q, steps, oc * oh * ow, None)
    }

    /// cb-core's output, NHWC.
    fn run(&self) -> Vec<i8> {
        let [h, w, c] = self.in_hwc;
        let [oh, ow] = self.out_hw;
        let oc = self.out_c;
        let bytes = self.model().to_bytes().unwrap();
        let mut out = vec![0i8; self.batch * oh * ow * oc];
        for b in 0..self.batch {
            // NHWC -> CHW.
            let sample = &self.input[b * h * w * c..(b + 1) * h * w * c];
            let mut chw = vec![0i8; h * w * c];
            for y in 0..h {
                for x in 0..w {
                    for i in 0..c {
                        chw[(i * h + y) * w + x] = sample[(y * w + x) * c + i];
                    }
                }
            }
            let got = run(&bytes, &chw);
            for o in 0..oc {
                for y in 0..oh {
                    for x in 0..ow {
                        out[((b * oh + y) * ow + x) * oc + o] = got[(o * oh + y) * ow + x];
                    }
                }
            }
        }
        out
    }
}

// conv_test.cc's common data.
const CONV_INPUT: [f32; 16] = [
    1., 1., 1., 1., 2., 2., 2., 2., 1., 2., 3., 4., 1., 2., 3., 4.,
];
const CONV_FILTER: [f32; 12] = [1., 2., 3., 4., -1., 1., -1., 1., -1., -1., 1., 1.];
const CONV_BIAS: [f32; 3] = [1., 2., 3.];
const CONV_GOLDEN: [f32; 12] = [18., 2., 5., 18., 2., 5., 17., 4., 3., 37., 4., 3.];
const RELU6_BIAS: [f32; 3] = [1., 2., -3.];

/// `TestConvQuantizedPerChannel` on conv_test.cc's common 2x2x4x1 input and
/// 3x2x2x1 filter with `common_conv_params` (VALID, stride 2, no activation):
/// input `Quantize`d, filter through `CreateSymmetricPerChannelQuantizedTensor`
/// (int8 or int4 range), bias through `CreatePerChannelQuantizedBiasTensor`.
fn per_channel_conv(
    input_q: QParams,
    output_q: QParams,
    bias: &[f32],
    weight_range: [i32; 2],
) -> ConvCase {
    let (filter, scales) = signed_symmetric_per_channel(&CONV_FILTER, 3, weight_range);
    ConvCase {
        batch: 2,
        in_hwc: [2, 4, 1],
        out_c: 3,
        kernel: [2, 2],
        stride: 2,
        padding: Padding::Valid,
        out_hw: [1, 2],
        input: quantize(&CONV_INPUT, input_q.scale, input_q.zero_point),
        filter,
        bias: per_channel_bias(bias, input_q.scale, &scales),
        requant: per_channel_requant(input_q.scale, &scales, output_q.scale),
        input_q,
        output_q,
        fused: Fused::None,
    }
}

const fn q(scale: f32, zero_point: i32) -> QParams {
    QParams { scale, zero_point }
}

#[test]
fn conv_simple_test_quantized_per_channel() {
    let (i, o) = (q(0.5, 0), q(1.0, 0));
    let c = per_channel_conv(i, o, &CONV_BIAS, [-128, 127]);
    assert_eq!(c.fingerprint(), 0xdda8_4107_ccff_25ab);
    let tflm = [18, 2, 5, 18, 2, 5, 17, 4, 3, 37, 4, 3];
    check(&c.run(), &tflm, &quantize(&CONV_GOLDEN, 1.0, 0), 1);
}

/// int4 filter: quantised to [-7, 7] with scales max|w| / 7, packed, then
/// unpacked to int8 by TFLM's Eval before `ConvPerChannel`.
#[test]
fn conv_simple_test_quantized_4bit_per_channel() {
    let (i, o) = (q(0.5, 0), q(1.0, 0));
    let c = per_channel_conv(i, o, &CONV_BIAS, [-8, 7]);
    assert_eq!(c.filter, [2, 3, 5, 7, -7, 7, -7, 7, -7, -7, 7, 7]);
    assert_eq!(c.fingerprint(), 0x3add_2c36_939d_84b2);
    // TFLM outputs 36 where the golden says 37 (within the test's tolerance 1).
    let tflm = [18, 2, 5, 18, 2, 5, 17, 4, 3, 36, 4, 3];
    check(&c.run(), &tflm, &quantize(&CONV_GOLDEN, 1.0, 0), 1);
}

/// Decompress TFLM's bit-packed LUT indices (MSB first, `bits` per index)
/// into values: element `i` of channel `i / per` looks up that channel's run
/// of `stride` entries in `table`.
fn decompress<T: Copy>(
    packed: &[u8],
    bits: usize,
    count: usize,
    per: usize,
    stride: usize,
    table: &[T],
) -> Vec<T> {
    (0..count)
        .map(|i| {
            let index = (0..bits).fold(0usize, |acc, b| {
                let bit = i * bits + b;
                acc << 1 | usize::from(packed[bit / 8] >> (7 - bit % 8) & 1)
            });
            table[(i / per) * stride + index]
        })
        .collect()
}

/// `USE_TFLM_COMPRESSION` only: a 1x2x3x2 input, two 2x2x2 filters, VALID,
/// stride 1; the filter's value tables `SymmetricPerChannelQuantize`d with
/// scales {1, 2} and indexed with 3-bit indices, the bias's with 1-bit ones.
#[test]
fn conv_simple_test_quantized_per_channel_compressed() {
    let (iq, oq) = (q(0.5, -1), q(0.5, -1));
    let scales = [1.0f32, 2.0];
    let input = [3., 2., 1., -1., -2., -3., 4., 3., 2., -2., -3., -4.];
    let table = symmetric_per_channel(
        &[
            1., 2., 3., 4., 5., 6., 0., 0., 1., 2., 3., 4., 5., 6., 7., 8.,
        ],
        &scales,
        symmetric_i8,
    );
    let filter = decompress(&[0x05, 0x34, 0xE5, 0xDE, 0x54, 0xC1], 3, 16, 8, 8, &table);
    // Decoded, the float filter is the test's "original filter data" comment:
    // [1, 2, 3, 4, 3, 4, 5, 6] and [7, 8, 5, 6, 3, 4, 1, 2] / 2, rounded.
    assert_eq!(filter, [1, 2, 3, 4, 3, 4, 5, 6, 4, 4, 3, 3, 2, 2, 1, 1]);
    let bias_table = per_channel_bias(&[3., -2.], iq.scale, &scales);
    let bias = decompress(&[0x00], 1, 2, 1, 1, &bias_table);
    let c = ConvCase {
        batch: 1,
        in_hwc: [2, 3, 2],
        out_c: 2,
        kernel: [2, 2],
        stride: 1,
        padding: Padding::Valid,
        out_hw: [1, 2],
        input: quantize(&input, iq.scale, iq.zero_point),
        filter,
        bias,
        requant: per_channel_requant(iq.scale, &scales, oq.scale),
        input_q: iq,
        output_q: oq,
        fused: Fused::None,
    };
    assert_eq!(c.fingerprint(), 0x9733_b7bd_d138_e4bd);
    let tflm = [61, 127, -115, -93];
    // The test compares with tolerance 1e-5: exact.
    check(
        &c.run(),
        &tflm,
        &quantize(&[31., 64., -57., -46.], oq.scale, oq.zero_point),
        0,
    );
}

/// "Relu6" by the output range only: `common_conv_params` has no fused
/// activation; scale 0.023529 and zero point -128 cover [0, 6].
#[test]
fn conv_simple_test_quantized_per_channel_relu6() {
    let s = q(0.023529, -128);
    let c = per_channel_conv(s, s, &RELU6_BIAS, [-128, 127]);
    assert_eq!(c.fingerprint(), 0xb5a6_fd1e_4bce_4461);
    // TFLM outputs 41 where the golden says 42 (within the test's tolerance 1).
    let tflm = [127, -43, -128, 127, -43, -128, 127, 41, -128, 127, 41, -128];
    let golden = [6., 2., 0., 6., 2., 0., 6., 4., 0., 6., 4., 0.];
    check(
        &c.run(),
        &tflm,
        &quantize(&golden, s.scale, s.zero_point),
        1,
    );
}

/// The common data as a 1x2x2x4 input and a 3x1x1x4 filter, stride 1.
fn kernel_1x1(input_q: QParams, output_q: QParams, bias: &[f32], fused: Fused) -> ConvCase {
    let mut c = per_channel_conv(input_q, output_q, bias, [-128, 127]);
    c.batch = 1;
    c.in_hwc = [2, 2, 4];
    c.kernel = [1, 1];
    c.stride = 1;
    c.out_hw = [2, 2];
    c.fused = fused;
    c
}

#[test]
fn conv_kernel_1x1_quantized_per_channel() {
    let c = kernel_1x1(q(0.5, 0), q(1.0, 0), &CONV_BIAS, Fused::None);
    assert_eq!(c.fingerprint(), 0xdda8_4107_ccff_25ab);
    let tflm = [11, 2, 3, 21, 2, 3, 31, 4, 7, 31, 4, 7];
    let golden = [11., 2., 3., 21., 2., 3., 31., 4., 7., 31., 4., 7.];
    check(&c.run(), &tflm, &quantize(&golden, 1.0, 0), 1);
}

/// Fused RELU6 on an output of scale 0.023529, zero point -128: its range
/// [-128 + round(0), -128 + round(6 / 0.023529) = 127] is all of int8, so
/// cb-core runs the convolution alone.
#[test]
fn conv_kernel_1x1_quantized_per_channel_relu6() {
    let s = q(0.023529, -128);
    let c = kernel_1x1(s, s, &RELU6_BIAS, Fused::Relu6);
    assert_eq!(activation_range(Fused::Relu6, s), [-128, 127]);
    assert_eq!(c.fingerprint(), 0xb5a6_fd1e_4bce_4461);
    // TFLM outputs 41 where the golden says 42 (tolerance 1).
    let tflm = [127, -43, -128, 127, -43, -128, 127, 41, -85, 127, 41, -85];
    let golden = [6., 2., 0., 6., 2., 0., 6., 4., 1., 6., 4., 1.];
    check(
        &c.run(),
        &tflm,
        &quantize(&golden, s.scale, s.zero_point),
        1,
    );
}

/// A per-tensor filter scale (1.0), broadcast to every channel by
/// `PopulateConvolutionQuantizationParams`; filter and input `Quantize`d, bias
/// `SymmetricQuantize`d with input_scale * output_scale (as the test writes it;
/// both 1).
#[test]
fn conv_broadcast_per_layer_quantization_to_per_channel_should_match_golden() {
    let s = q(1.0, 0);
    let c = ConvCase {
        input: quantize(&CONV_INPUT, 1.0, 0),
        filter: quantize(&CONV_FILTER, 1.0, 0),
        bias: symmetric_quantize_i32(&CONV_BIAS, 1.0 * 1.0),
        requant: per_channel_requant(1.0, &[1.0; 3], 1.0),
        ..per_channel_conv(s, s, &CONV_BIAS, [-128, 127])
    };
    assert_eq!(c.fingerprint(), 0x8e44_aca6_ef76_baa8);
    let tflm = [18, 2, 5, 18, 2, 5, 17, 4, 3, 37, 4, 3];
    // Default tolerance 1e-5: exact.
    check(&c.run(), &tflm, &quantize(&CONV_GOLDEN, 1.0, 0), 0);
}

/// testdata/conv_test_data.cc's int8 5x5 input and 3x3 filter, SAME padding,
/// stride 2 (`common_conv_params`): padding 1 on every side, 3x3 output.
#[test]
fn conv_int8_filter_1x3x3x1_should_match_golden_odd_input_padding_same() {
    const INPUT: [i8; 25] = [
        -128, -111, -95, -79, -63, -47, -31, -15, 1, 17, 33, 49, 65, 81, 97, 113, 127, 100, 80, 60,
        40, 20, 0, -20, -40,
    ];
    const FILTER: [i8; 9] = [22, -98, 78, -127, 101, 47, 87, 12, -15];
    const GOLDEN: [i8; 9] = [-6, 25, 30, 58, 76, 7, 50, -11, -59];
    let (iq, oq) = (q(0.00392120517, -128), q(0.00627814838, -7));
    assert_eq!(tflm_padding(Padding::Same, 5, 3, 2), [3, 1, 0]);
    let c = ConvCase {
        batch: 1,
        in_hwc: [5, 5, 1],
        out_c: 1,
        kernel: [3, 3],
        stride: 2,
        padding: Padding::Same,
        out_hw: [3, 3],
        input: INPUT.to_vec(),
        filter: FILTER.to_vec(),
        bias: vec![0],
        requant: per_channel_requant(iq.scale, &[0.00448552053], oq.scale),
        input_q: iq,
        output_q: oq,
        fused: Fused::None,
    };
    assert_eq!(c.fingerprint(), 0xa441_7027_2f3c_d45f);
    let tflm = [-6, 25, 30, 58, 76, 7, 50, -11, -59];
    check(&c.run(), &tflm, &GOLDEN, 1);
}

/// The skip reasons of two conv cases, checked: TFLM's geometry there is not
/// a symmetric padding.
#[test]
fn skipped_geometries_are_not_expressible() {
    // Int8Filter1x3x3x1ShouldMatchGoldenEvenInputPaddingSame: 4x4, 3x3, stride
    // 2, SAME: 2x2 output, padding 0 before and 1 after.
    assert_eq!(tflm_padding(Padding::Same, 4, 3, 2), [2, 0, 1]);
    // Int8Filter8x3x3x3PerChannelScaleRelu6ShouldMatchGolden: 32x32, 3x3,
    // stride 2, VALID gives 15, the output tensor is 16x16.
    assert_eq!(tflm_padding(Padding::Valid, 32, 3, 2)[0], 15);
}

/// Int8Input32x1Filter32x32ShouldMatchGolden's filter, `(i * 25) % 256 - 128`
/// `Quantize`d with scale 1, holds -128 four times; cb-core's loader refuses
/// such a blob.
#[test]
fn a_weight_of_minus_128_is_rejected() {
    let values: Vec<f32> = (0..32 * 32)
        .map(|i| ((i * 25) % 256 - 128) as f32)
        .collect();
    let filter = quantize(&values, 1.0, 0);
    assert_eq!(filter.iter().filter(|&&w| w == -128).count(), 4);
    let c = ConvCase {
        batch: 1,
        in_hwc: [1, 1, 32],
        out_c: 32,
        kernel: [1, 1],
        stride: 1,
        padding: Padding::Valid,
        out_hw: [1, 1],
        input: vec![0; 32],
        filter,
        bias: vec![0; 32],
        requant: per_channel_requant(1.0, &[1.0; 32], 50.0),
        input_q: q(1.0, 0),
        output_q: q(50.0, 0),
        fused: Fused::None,
    };
    let bytes = c.model().to_bytes_unchecked().unwrap();
    match QuantModel::from_bytes(&bytes) {
        Err(Error::InvalidQuantisation { reason }) => assert!(reason.contains("-128"), "{reason}"),
        other => panic!("{other:?}"),
    }
}

// ---------------------------------------------------------------------------
// Fully connected.
// ---------------------------------------------------------------------------

/// One int8 fully connected case in TFLM's terms (`[out, in]` weights).
struct FcCase {
    batches: usize,
    inputs: usize,
    outputs: usize,
    input: Vec<i8>,
    weight: Vec<i8>,
    /// `None`: the test's null bias.
    bias: Option<Vec<i32>>,
    requant: Vec<Requant>,
    input_q: QParams,
    output_q: QParams,
    fused: Fused,
}

impl FcCase {
    fn fingerprint(&self) -> u64 {
        Fnv::new()
            .i8s(&self.input)
            .i8s(&self.weight)
            .i32s(self.bias.as_deref().unwrap_or(&[]))
            .requants(&self.requant)
            .0
    }

    /// cb-core's weights and biases: TFLM's `[out, in]` as it is (int8
    /// blobs' layout from format version 3), a null bias as zeros.
    fn linear(&self) -> Linear {
        let (n, m) = (self.inputs, self.outputs);
        Linear {
            shape: vec![m, n],
            weight: self.weight.clone(),
            bias: self.bias.clone().unwrap_or_else(|| vec![0; m]),
            requant: self.requant.clone(),
        }
    }

    fn run_batches(&self, bytes: &[u8]) -> Vec<i8> {
        self.input
            .chunks(self.inputs)
            .flat_map(|x| run(bytes, x))
            .collect()
    }

    /// cb-core's output with the layer in the trunk (Flatten, Dense,
    /// activation, identity head).
    fn run_trunk(&self) -> Vec<i8> {
        let mut steps = vec![
            Step::keep(Layer::Flatten, self.input_q),
            Step {
                layer: Layer::Dense {
                    out: self.outputs as u32,
                },
                output: self.output_q,
                act: ActQuant::None,
                linear: Some(self.linear()),
            },
        ];
        if let Some(a) = cb_activation(self.fused, self.output_q) {
            steps.push(Step::keep(Layer::Activation(a), self.output_q));
        }
        let bytes = blob([1, 1, self.inputs], self.input_q, steps, self.outputs, None);
        self.run_batches(&bytes)
    }

    /// cb-core's output with the layer as the value head (no activation).
    fn run_head(&self) -> Vec<i8> {
        assert_eq!(cb_activation(self.fused, self.output_q), None);
        let steps = vec![Step::keep(Layer::Flatten, self.input_q)];
        let head = Some((self.linear(), self.output_q));
        let bytes = blob([1, 1, self.inputs], self.input_q, steps, self.outputs, head);
        self.run_batches(&bytes)
    }

    fn check(&self, tflm: &[i8], golden: &[i8], tolerance: i32) {
        check(&self.run_trunk(), tflm, golden, tolerance);
        if cb_activation(self.fused, self.output_q).is_none() {
            check(&self.run_head(), tflm, golden, tolerance);
        }
    }
}

// fully_connected_test.cc's simple data: 2x10 input, 3x10 weights.
const FC_INPUT: [f32; 20] = [
    1., 2., 3., 4., 5., 6., 7., 8., -9., -10., 1., 2., 3., 4., 5., 6., 7., -8., 9., -10.,
];
const FC_WEIGHTS: [f32; 30] = [
    1., 2., 3., 4., 5., 6., 7., 8., 9., 10., 1., 2., 3., 4., 5., 6., 7., 8., 9., 10., 1., 2., 3.,
    4., 5., 6., 7., 8., 9., 10.,
];
const FC_BIAS: [f32; 3] = [1., 2., 3.];
const FC_GOLDEN: [f32; 6] = [24., 25., 26., 58., 59., 60.];

/// `TestFullyConnectedQuantized` (per tensor): input and weights `Quantize`d
/// (weight zero point 0), bias `CreateQuantizedBiasTensor`
/// (`SymmetricQuantize` with input_scale * weights_scale), multiplier from
/// `GetQuantizedConvolutionMultipler`.
fn per_tensor_fc(
    input: &[f32],
    weights: &[f32],
    bias: Option<&[f32]>,
    [input_q, output_q]: [QParams; 2],
    weights_scale: f32,
    fused: Fused,
) -> FcCase {
    let outputs = weights.len() / 10;
    FcCase {
        batches: 2,
        inputs: 10,
        outputs,
        input: quantize(input, input_q.scale, input_q.zero_point),
        weight: quantize(weights, weights_scale, 0),
        bias: bias.map(|b| symmetric_quantize_i32(b, input_q.scale * weights_scale)),
        requant: per_tensor_fc_requant(input_q.scale, weights_scale, output_q.scale, outputs),
        input_q,
        output_q,
        fused,
    }
}

const FC_SIMPLE_Q: [QParams; 2] = [q(1.0, -1), q(0.5, -1)];

#[test]
fn fc_simple_test_quantized_int8() {
    let c = per_tensor_fc(
        &FC_INPUT,
        &FC_WEIGHTS,
        Some(&FC_BIAS),
        FC_SIMPLE_Q,
        1.0,
        Fused::None,
    );
    assert_eq!(c.fingerprint(), 0x66c1_5da3_f36c_deda);
    let tflm = [47, 49, 51, 115, 117, 119];
    c.check(&tflm, &quantize(&FC_GOLDEN, 0.5, -1), 0);
}

/// The same tensors with a 1x1x2x10 input: TFLM flattens all but the last
/// dimension into the batch.
#[test]
fn fc_simple_test_4d_input_quantized_int8() {
    let c = per_tensor_fc(
        &FC_INPUT,
        &FC_WEIGHTS,
        Some(&FC_BIAS),
        FC_SIMPLE_Q,
        1.0,
        Fused::None,
    );
    let dims = [1, 1, 2, 10];
    assert_eq!([c.batches, c.inputs], [dims[..3].iter().product(), dims[3]]);
    assert_eq!(c.fingerprint(), 0x66c1_5da3_f36c_deda);
    let tflm = [47, 49, 51, 115, 117, 119];
    c.check(&tflm, &quantize(&FC_GOLDEN, 0.5, -1), 0);
}

/// `USE_TFLM_COMPRESSION` only: weights from the value table 1..10
/// (`SymmetricQuantize`d with scale 1) through 4-bit indices, bias from the
/// quantised bias through 2-bit indices. Decompressed, the tensors are
/// SimpleTestQuantizedInt8's (same fingerprint).
#[test]
fn fc_simple_test_quantized_int8_compressed() {
    let [iq, oq] = FC_SIMPLE_Q;
    let table: Vec<i8> = (1..=10).map(|v| symmetric_i8(v as f32, 1.0)).collect();
    let packed = [
        0x01, 0x23, 0x45, 0x67, 0x89, 0x01, 0x23, 0x45, 0x67, 0x89, 0x01, 0x23, 0x45, 0x67, 0x89,
    ];
    let weight = decompress(&packed, 4, 30, 30, 10, &table);
    let bias_table = symmetric_quantize_i32(&FC_BIAS, iq.scale * 1.0);
    let bias = decompress(&[0x18], 2, 3, 3, 3, &bias_table);
    let c = FcCase {
        batches: 2,
        inputs: 10,
        outputs: 3,
        input: quantize(&FC_INPUT, iq.scale, iq.zero_point),
        weight,
        bias: Some(bias),
        requant: per_tensor_fc_requant(iq.scale, 1.0, oq.scale, 3),
        input_q: iq,
        output_q: oq,
        fused: Fused::None,
    };
    assert_eq!(c.fingerprint(), 0x66c1_5da3_f36c_deda);
    let tflm = [47, 49, 51, 115, 117, 119];
    c.check(&tflm, &quantize(&FC_GOLDEN, 0.5, -1), 0);
}

/// `TestFullyConnectedQuantizedPerChannel`: weights
/// `SymmetricPerChannelQuantize`d with the given scales {0.2, 0.25, 0.5}, bias
/// through `CreatePerChannelQuantizedBiasTensor`.
#[test]
fn fc_simple_test_quantized_per_channel_int8() {
    let (iq, oq) = (q(0.5, -1), q(1.0, -1));
    let scales = [0.2f32, 0.25, 0.5];
    let c = FcCase {
        batches: 2,
        inputs: 10,
        outputs: 3,
        input: quantize(&FC_INPUT, iq.scale, iq.zero_point),
        weight: symmetric_per_channel(&FC_WEIGHTS, &scales, symmetric_i8),
        bias: Some(per_channel_bias(&FC_BIAS, iq.scale, &scales)),
        requant: per_channel_requant(iq.scale, &scales, oq.scale),
        input_q: iq,
        output_q: oq,
        fused: Fused::None,
    };
    assert_eq!(c.fingerprint(), 0x2920_a517_a4f9_495f);
    let tflm = [23, 24, 25, 57, 58, 59];
    c.check(&tflm, &quantize(&FC_GOLDEN, oq.scale, oq.zero_point), 1);
}

/// Fused ReLU on an output with zero point -128: TFLM clamps at
/// max(-128, -128 + round(0)) = -128, cb-core's ReLU at the zero point.
#[test]
fn fc_simple_test_quantized_int8_relu() {
    let weights: [f32; 30] = core::array::from_fn(|i| {
        let v = (i % 10 + 1) as f32;
        if i / 10 == 1 { -v } else { v }
    });
    let q2 = [q(1.0, -1), q(0.5, -128)];
    let c = per_tensor_fc(
        &FC_INPUT,
        &weights,
        Some(&[1., -2., 3.]),
        q2,
        1.0,
        Fused::Relu,
    );
    assert_eq!(activation_range(Fused::Relu, q2[1]), [-128, 127]);
    assert_eq!(cb_activation(Fused::Relu, q2[1]), Some(Activation::Relu));
    assert_eq!(c.fingerprint(), 0x2a30_0581_1d09_a847);
    let tflm = [-80, -128, -76, -12, -128, -8];
    let golden = [24., 0., 26., 58., 0., 60.];
    c.check(&tflm, &quantize(&golden, 0.5, -128), 0);
}

/// A null bias (two input tensors): cb-core gets zeros.
#[test]
fn fc_simple_test_quantized_int8_null_bias() {
    let c = per_tensor_fc(&FC_INPUT, &FC_WEIGHTS, None, FC_SIMPLE_Q, 1.0, Fused::None);
    assert_eq!(c.fingerprint(), 0x8fa4_c5da_196d_309a);
    let tflm = [45, 45, 45, 113, 113, 113];
    let golden = [23., 23., 23., 57., 57., 57.];
    c.check(&tflm, &quantize(&golden, 0.5, -1), 0);
}

/// int4 weights -2..7 (`Quantize`d with scale 1, packed two per byte, unpacked
/// to int8 by Eval) and a null bias.
#[test]
fn fc_simple_test_quantized_int4_weights() {
    let weights: [f32; 30] = core::array::from_fn(|i| (i % 10) as f32 - 2.0);
    let c = per_tensor_fc(&FC_INPUT, &weights, None, FC_SIMPLE_Q, 1.0, Fused::None);
    assert!(c.weight.iter().all(|w| (-8..=7).contains(w)));
    assert_eq!(c.fingerprint(), 0x9fa9_b790_0f80_e8f6);
    let tflm = [-57, -57, -57, -1, -1, -1];
    let golden = [-28., -28., -28., 0., 0., 0.];
    c.check(&tflm, &quantize(&golden, 0.5, -1), 0);
}

/// A 1x64 input and 16x64 weights "similar to a real model". The test's scales
/// are unsuffixed C++ literals (doubles rounded to float) like the data.
#[test]
fn fc_representative_1x64_input_1x16_output_quantized_int8() {
    let f = |v: &[f64]| -> Vec<f32> { v.iter().map(|&x| x as f32).collect() };
    let (iq, oq) = (q(0.051445f64 as f32, -128), q(0.069785f64 as f32, -9));
    let ws = 0.005660f64 as f32;
    let c = FcCase {
        batches: 1,
        inputs: 64,
        outputs: 16,
        input: quantize(&f(&REP_INPUT), iq.scale, iq.zero_point),
        weight: quantize(&f(&REP_WEIGHTS), ws, 0),
        bias: Some(symmetric_quantize_i32(&f(&REP_BIAS), iq.scale * ws)),
        requant: per_tensor_fc_requant(iq.scale, ws, oq.scale, 16),
        input_q: iq,
        output_q: oq,
        fused: Fused::None,
    };
    assert_eq!(c.fingerprint(), 0xf2c1_b746_6407_2a25);
    let tflm = [
        46, -51, 53, -27, -32, -49, -10, -58, -24, -112, -30, -15, 16, -19, -4, 30,
    ];
    c.check(
        &tflm,
        &quantize(&f(&REP_GOLDEN), oq.scale, oq.zero_point),
        0,
    );
}

// ---------------------------------------------------------------------------
// Leaky ReLU.
// ---------------------------------------------------------------------------

/// `TestLeakyReluQuantized` (input and output both `p`), with
/// `CalculateOpDataLeakyRelu`'s rescales `double(float(in_scale * alpha /
/// out_scale))` and `double(float(in_scale / out_scale))`. Returns cb-core's
/// output and the fingerprint.
fn leaky(input: &[f32], alpha: f32, p: QParams) -> (Vec<i8>, u64) {
    let (in_q, out_q) = (p, p);
    let x = quantize(input, in_q.scale, in_q.zero_point);
    let alpha_q = requant(f64::from(in_q.scale * alpha / out_q.scale));
    let identity = requant(f64::from(in_q.scale / out_q.scale));
    let fingerprint = Fnv::new()
        .i8s(&x)
        .i32s(&[
            identity.multiplier,
            identity.shift,
            alpha_q.multiplier,
            alpha_q.shift,
        ])
        .0;
    let n = x.len();
    let steps = vec![
        Step {
            layer: Layer::Activation(Activation::LeakyRelu { slope: alpha }),
            output: out_q,
            act: ActQuant::LeakyRelu {
                identity,
                alpha: alpha_q,
            },
            linear: None,
        },
        Step::keep(Layer::Flatten, out_q),
    ];
    let bytes = blob([1, 1, n], in_q, steps, n, None);
    (run(&bytes, &x), fingerprint)
}

/// The TFLM test's check: dequantised output within `tolerance` of `expect`.
fn check_leaky(got: &[i8], tflm: &[i8], expect: &[f32], p: QParams, tolerance: f32) {
    assert_eq!(got, tflm, "cb-core vs TFLM's reference kernel");
    for (i, (&g, &e)) in got.iter().zip(expect).enumerate() {
        let d = dequantize(g, p);
        assert!((d - e).abs() <= tolerance, "element {i}: {d} vs {e}");
    }
}

/// `kQuantizedTolerance` = 2 * (1. / 256).
const LEAKY_TOLERANCE: f64 = 2.0 * (1.0 / 256.0);

#[test]
fn leaky_relu_quantized_activations_op_test_leaky_relu_int8_1() {
    let p = q(0.1, 0);
    let (got, fingerprint) = leaky(&[0.0, 1.0, 3.0, 1.0, -1.0, -2.0], 0.5, p);
    assert_eq!(fingerprint, 0x7c10_63d2_a495_0f80);
    let tflm = [0, 10, 30, 10, -5, -10];
    check_leaky(
        &got,
        &tflm,
        &[0.0, 1.0, 3.0, 1.0, -0.5, -1.0],
        p,
        LEAKY_TOLERANCE as f32,
    );
}

/// `QuantizedActivationsOpTestLeakyRelu<int8_t>`: range {-5, 5 * 127 / 128},
/// `ScaleFromMinMax` and `ZeroPointFromMinMax` (scale 5 / 128, zero point 0),
/// alpha 0.1, tolerance 5 * kQuantizedTolerance.
#[test]
fn leaky_relu_quantized_activations_op_test_leaky_relu_int8_2() {
    let (k_min, k_max) = (-1.0f32, 127.0f32 / (127 + 1) as f32);
    let (min, max) = (5.0 * k_min, 5.0 * k_max);
    // ScaleFromMinMax<int8_t>: (max - min) / float(127.0 - (-128)).
    let scale = (max - min) / (127.0f64 - -128.0) as f32;
    // ZeroPointFromMinMax<int8_t>: -128 + int(roundf(-min / scale)).
    let zero_point = -128 + (-min / scale).round() as i32;
    let p = q(scale, zero_point);
    assert_eq!(p, q(0.0390625, 0));
    let input: [f32; 25] = [
        -5.0, -4.6, -4.2, -3.8, -3.4, -3.0, -2.6, -2.2, -1.8, -1.4, -1.0, -0.6, -0.2, 0.2, 0.6,
        1.0, 1.4, 1.8, 2.2, 2.6, 3.0, 3.4, 3.8, 4.2, 4.6,
    ];
    let expect: [f32; 25] = [
        -0.50, -0.46, -0.42, -0.38, -0.34, -0.30, -0.26, -0.22, -0.18, -0.14, -0.10, -0.06, -0.02,
        0.20, 0.60, 1.00, 1.40, 1.80, 2.20, 2.60, 3.00, 3.40, 3.80, 4.20, 4.60,
    ];
    let (got, fingerprint) = leaky(&input, 0.1, p);
    assert_eq!(fingerprint, 0x9d25_d8d1_5a7c_a28a);
    let tflm = [
        -13, -12, -11, -10, -9, -8, -7, -6, -5, -4, -3, -2, -1, 5, 15, 26, 36, 46, 56, 67, 77, 87,
        97, 108, 118,
    ];
    check_leaky(&got, &tflm, &expect, p, (LEAKY_TOLERANCE * 5.0) as f32);
}

// ---------------------------------------------------------------------------
// fully_connected_test.cc's representative_64x16 data (unsuffixed C++
// literals: double, then float).
// ---------------------------------------------------------------------------

const REP_INPUT: [f64; 64] = [
    0.0000, 0.1543, 0.0000, 0.0000, 1.8520, 0.0000, 4.7844, 1.1832, 0.0000, 0.0000, 0.0000, 0.0000,
    0.0000, 0.0000, 1.5948, 0.0000, 1.5948, 1.9549, 0.0000, 1.2347, 0.0000, 1.5948, 1.5948, 0.5145,
    0.0000, 0.0000, 0.0000, 0.0000, 2.6237, 0.0000, 0.0000, 0.0000, 1.3890, 5.3503, 2.3665, 2.9838,
    0.0000, 1.2861, 0.0000, 3.0867, 0.9775, 0.0000, 5.9676, 0.0000, 0.0000, 1.4405, 0.5145, 2.5723,
    3.1896, 4.4757, 0.0000, 0.0000, 0.0000, 0.0000, 4.1671, 0.0000, 2.8295, 3.0353, 0.0000, 2.7780,
    0.0000, 0.0000, 0.0000, 0.0000,
];
const REP_WEIGHTS: [f64; 1024] = [
    -0.1075, 0.1245, 0.1811, -0.1302, -0.1868, 0.0679, 0.1245, 0.2321, -0.1981, -0.2094, 0.1358,
    -0.1698, 0.0113, 0.0566, 0.1358, -0.2490, 0.0000, -0.1189, -0.0170, -0.0396, -0.3113, 0.1641,
    -0.4188, 0.0566, -0.4471, 0.4754, -0.0396, 0.0113, -0.0340, 0.0170, 0.0170, 0.1811, -0.0792,
    0.4981, 0.2490, -0.1924, 0.0792, 0.1868, -0.1075, -0.3962, 0.1358, 0.2547, -0.1245, -0.0962,
    -0.0283, 0.4132, -0.0057, -0.5150, 0.1019, 0.1585, -0.0962, -0.2207, -0.2377, 0.2830, 0.4471,
    0.0170, 0.0566, 0.2038, 0.1019, -0.0226, 0.2830, 0.1415, 0.0283, -0.0792, 0.4301, 0.3226,
    -0.1132, 0.4981, -0.3849, -0.2943, -0.2547, -0.2264, 0.0453, -0.0170, 0.0396, 0.1415, 0.3000,
    0.2547, 0.0962, 0.2151, -0.1585, -0.1302, -0.0057, -0.2773, 0.0283, -0.0906, 0.1302, -0.1075,
    -0.0566, 0.1755, 0.2773, 0.0283, 0.0566, 0.1528, -0.0736, -0.2830, 0.0792, 0.0962, -0.2321,
    -0.0113, 0.2660, -0.2887, -0.0566, 0.0057, -0.2547, -0.0679, -0.2321, 0.0340, 0.1868, 0.2490,
    0.2264, -0.3509, 0.1585, -0.0849, -0.0623, 0.1132, 0.3396, -0.2490, 0.1528, 0.0679, 0.1755,
    0.4754, -0.0057, -0.2151, -0.1415, -0.1302, -0.2717, 0.1641, 0.5037, -0.2321, 0.0170, -0.1755,
    -0.1075, -0.0226, 0.2038, -0.0340, -0.5150, -0.3113, 0.1472, -0.0226, 0.1528, 0.1189, -0.1472,
    0.0396, -0.3000, -0.1924, -0.0283, 0.0283, 0.1641, 0.0736, 0.1472, -0.1755, -0.1132, 0.0113,
    -0.1868, -0.2604, -0.3283, -0.0509, 0.0283, -0.0679, 0.0623, 0.0792, -0.0283, -0.0962, 0.0396,
    0.1641, 0.4584, 0.3226, 0.0226, -0.1811, 0.2377, -0.1019, 0.2321, 0.1811, -0.1924, -0.0057,
    0.0736, 0.0113, 0.2547, -0.2264, -0.0170, -0.0396, 0.1245, -0.1415, 0.1755, 0.3679, -0.2377,
    -0.0396, -0.1585, -0.3000, -0.1641, -0.1302, -0.0396, -0.1698, 0.1189, 0.2434, 0.1132, -0.1245,
    -0.1415, 0.0453, 0.1868, -0.0906, -0.1189, -0.0509, 0.0057, -0.1189, -0.0057, 0.0170, -0.1924,
    0.2207, 0.0792, -0.4641, -0.2660, 0.2943, 0.1358, -0.0340, -0.3339, -0.1189, 0.0906, -0.4358,
    0.0453, -0.1755, 0.1415, 0.0340, 0.1924, -0.0057, 0.2321, -0.2094, -0.1132, 0.0000, 0.1924,
    -0.3000, 0.0340, -0.3396, -0.0906, -0.0340, 0.1641, -0.0226, -0.1472, -0.1019, 0.2377, -0.0962,
    -0.3396, -0.5433, 0.0906, 0.2151, -0.0679, 0.1755, 0.1528, 0.0283, -0.4188, -0.0340, -0.0057,
    -0.0679, 0.0509, 0.1472, -0.3849, -0.0113, 0.3962, 0.0849, 0.1472, 0.0340, -0.1358, 0.1641,
    -0.2038, 0.2151, -0.1189, -0.3679, 0.0906, -0.0679, 0.5716, -0.0057, -0.0736, 0.0113, 0.2830,
    -0.2887, 0.0396, 0.0849, -0.0736, -0.0736, -0.3679, 0.2264, 0.0113, -0.1641, 0.0396, -0.1132,
    -0.0623, 0.3113, 0.5999, -0.1415, 0.1472, -0.2038, -0.1132, -0.2377, 0.0566, 0.1755, -0.0057,
    -0.0453, 0.0226, 0.1132, 0.1698, 0.0340, -0.0226, 0.0226, 0.4415, -0.3792, 0.0792, 0.3736,
    -0.5999, -0.3056, -0.1924, -0.1132, -0.0962, 0.0283, 0.0000, -0.3339, -0.3226, 0.3679, -0.0453,
    -0.1641, 0.0170, 0.1302, -0.0170, -0.0509, 0.1755, -0.0283, -0.1302, -0.2887, -0.0679, 0.0340,
    0.4641, 0.2321, 0.7188, 0.3339, -0.1075, 0.4754, -0.0226, 0.3226, -0.1528, -0.0849, 0.0509,
    -0.1981, 0.0113, 0.2321, 0.2773, -0.1019, 0.4075, 0.0396, 0.0792, 0.1132, -0.0906, -0.4188,
    0.1924, -0.3679, -0.6396, 0.1358, 0.4981, 0.4132, -0.0283, 0.3849, -0.3509, -0.0566, -0.0962,
    0.3113, -0.1811, 0.4019, 0.0453, -0.0057, -0.1868, -0.2490, -0.0792, -0.3622, 0.1924, -0.0453,
    -0.1528, -0.1811, 0.5943, -0.1302, 0.3170, -0.0170, 0.0509, -0.1528, -0.1755, 0.5547, 0.2490,
    -0.0906, 0.0000, 0.1698, 0.0000, 0.0340, -0.1132, -0.0509, -0.1755, -0.2943, 0.1472, 0.0849,
    0.0000, 0.1528, -0.0566, 0.1528, -0.5264, -0.5320, -0.0736, 0.0566, 0.2604, -0.4075, 0.0962,
    -0.3453, -0.1415, 0.0057, 0.3905, 0.2830, 0.3679, 0.5320, -0.2660, 0.0340, 0.0736, 0.0057,
    0.2207, 0.4471, 0.0849, 0.3000, -0.0057, -0.0623, 0.1415, -0.0566, 0.5264, -0.0340, 0.0226,
    -0.0623, -0.0113, -0.5037, -0.4471, 0.0170, -0.0396, -0.1358, -0.1698, 0.1924, 0.0057, -0.1585,
    0.0849, -0.1698, 0.0057, -0.1245, -0.0170, -0.1755, -0.0792, 0.5264, 0.1358, 0.2434, 0.1585,
    -0.4188, -0.1472, -0.1358, -0.0849, -0.1189, 0.5037, 0.0736, -0.0453, -0.2434, 0.1868, -0.0679,
    0.1415, -0.2717, 0.2604, 0.0057, -0.1528, -0.1811, 0.0226, -0.1641, 0.3170, -0.1981, 0.1245,
    0.0226, 0.0566, 0.2830, -0.1755, 0.0396, -0.2094, 0.1924, 0.1698, 0.0283, 0.1641, 0.0849,
    0.0000, -0.1698, -0.1415, -0.3000, 0.4471, 0.3056, -0.0283, -0.4245, -0.0453, 0.0226, 0.0000,
    -0.1075, -0.1528, -0.3226, 0.2773, -0.2264, -0.1811, 0.1755, -0.3566, -0.4188, 0.1755, -0.0057,
    0.2038, 0.1075, 0.3679, -0.0792, 0.2207, -0.0453, 0.3736, 0.2943, -0.0113, -0.0623, 0.2264,
    0.0113, -0.0396, -0.2207, 0.0453, -0.2830, -0.1302, 0.0623, -0.1924, -0.1811, -0.2717, 0.2830,
    0.2094, 0.0170, -0.3170, -0.0283, -0.1189, -0.0509, -0.0566, -0.3622, 0.1132, -0.0906, 0.1132,
    0.4019, -0.4698, -0.1019, -0.1075, -0.2094, -0.2207, -0.0509, 0.0057, 0.1019, -0.0509, 0.2264,
    -0.5716, 0.0226, -0.4019, 0.1641, -0.3000, 0.3849, 0.1245, 0.0679, 0.3056, 0.2377, 0.0679,
    -0.0170, -0.5377, -0.0170, 0.0057, 0.1358, -0.1132, -0.2038, 0.0679, 0.1075, -0.2773, 0.5943,
    0.0623, -0.1472, 0.3566, 0.0396, -0.2377, 0.2604, 0.0849, 0.1358, -0.3792, -0.0340, -0.1415,
    0.3566, -0.3736, 0.1245, 0.0566, 0.3396, 0.0736, 0.4019, -0.1528, 0.1075, 0.0792, -0.2547,
    0.0453, -0.1755, 0.1868, -0.2547, 0.1075, 0.0623, 0.1698, -0.0170, 0.1585, -0.0736, -0.4358,
    -0.0113, -0.6792, -0.0849, -0.0396, -0.6056, 0.1358, 0.1189, 0.2547, 0.1528, 0.2887, 0.0453,
    -0.1075, -0.3283, -0.0453, -0.0509, 0.2038, 0.2547, 0.0849, -0.0566, -0.1698, 0.0509, -0.0113,
    -0.1585, 0.1924, -0.0792, -0.1868, 0.0509, -0.1698, -0.0849, -0.0170, 0.0453, 0.3170, 0.0906,
    -0.5943, -0.1245, 0.1585, -0.1755, -0.2151, 0.0906, 0.1924, 0.3170, -0.2490, -0.5660, -0.0283,
    0.0962, -0.1358, 0.1585, 0.0057, -0.2604, 0.1189, -0.0170, 0.3509, 0.0623, 0.0679, -0.1302,
    -0.0792, 0.0906, -0.0792, 0.0849, -0.1924, 0.2604, -0.1245, -0.3679, 0.0340, 0.0113, -0.1698,
    0.2490, 0.0283, 0.1019, -0.3736, 0.1019, -0.2207, -0.0340, 0.3170, 0.1755, 0.0962, 0.3226,
    -0.0113, -0.1189, -0.2321, -0.0226, -0.2434, -0.0170, -0.1585, -0.0283, -0.1132, 0.0679,
    -0.4188, -0.0453, 0.1528, -0.1302, -0.3792, 0.1415, -0.1358, -0.1811, 0.1302, 0.1415, 0.5207,
    0.0509, -0.1358, -0.0396, -0.2434, 0.0396, 0.0792, -0.2264, -0.1415, 0.0906, 0.1245, 0.0170,
    0.0623, -0.1415, 0.2773, -0.3566, -0.0396, 0.2887, 0.4188, 0.1698, -0.2547, 0.1132, -0.0453,
    -0.0113, -0.1358, 0.1075, 0.0566, 0.1075, 0.2604, -0.0849, -0.2490, 0.1415, 0.0509, -0.2151,
    0.0340, 0.1698, 0.0509, -0.0906, 0.0566, -0.1075, -0.2151, 0.2038, -0.1924, -0.0113, 0.2830,
    0.1358, -0.1189, 0.0113, -0.5603, -0.2830, -0.2943, 0.0453, -0.0396, 0.1358, 0.0566, 0.2038,
    -0.3283, -0.0509, 0.0509, 0.1641, 0.2094, -0.2038, -0.1868, -0.1585, -0.2207, -0.1302, 0.0396,
    -0.1019, -0.0679, 0.1075, -0.4584, -0.2207, 0.2434, -0.0113, 0.0849, 0.1755, -0.3056, 0.1585,
    -0.2547, 0.0453, 0.0906, -0.1358, -0.0679, -0.0509, 0.0679, -0.3509, 0.0057, 0.0453, 0.4132,
    -0.1981, 0.2264, -0.0736, 0.1075, 0.0679, -0.0906, -0.3113, 0.0509, 0.0849, 0.2604, 0.0623,
    -0.3113, 0.3849, 0.0000, 0.6396, -0.2038, -0.1019, 0.1245, -0.0453, 0.1641, 0.1075, -0.1075,
    -0.2660, -0.4528, -0.0566, -0.0170, 0.0453, 0.0340, 0.1189, -0.2434, -0.0283, -0.1811, 0.2547,
    0.0000, -0.0226, 0.4471, 0.1019, -0.1472, 0.0849, 0.1075, 0.1075, 0.0283, -0.2773, 0.4415,
    -0.1811, 0.2717, 0.3170, 0.0509, 0.0623, -0.0962, 0.1585, -0.0792, -0.1811, -0.0792, -0.3283,
    0.0962, -0.1698, -0.0736, 0.0453, 0.0962, -0.3566, -0.4584, 0.3396, -0.4811, 0.3056, -0.1755,
    0.2490, -0.1698, -0.2377, -0.3339, -0.0453, 0.1811, 0.0736, 0.0340, -0.0962, -0.0113, -0.3056,
    -0.3339, 0.2038, 0.2038, -0.1924, 0.2547, -0.4471, -0.0849, -0.2038, 0.3566, -0.4811, 0.3453,
    0.0849, 0.1189, 0.3170, -0.1358, 0.2717, 0.0113, -0.4754, -0.1924, 0.4245, -0.2773, 0.3453,
    0.2264, 0.2943, 0.5320, 0.2773, -0.2264, -0.1019, -0.1132, -0.3962, 0.3679, 0.0509, -0.0623,
    -0.0906, -0.5603, -0.1641, -0.3170, -0.2377, 0.1415, -0.0509, 0.0792, 0.0170, -0.0226, -0.0057,
    -0.1358, -0.4245, 0.3905, 0.3113, 0.0340, -0.1189, 0.2887, -0.2943, -0.3056, 0.2434, 0.1019,
    -0.0170, 0.3849, 0.1528, -0.0736, -0.0170, 0.0792, 0.1755, 0.0509, 0.3509, 0.1472, 0.1528,
    0.1472, 0.0057, 0.0113, -0.0113, -0.3283, -0.3962, -0.0792, -0.1245, -0.0283, -0.1868, 0.4019,
    0.2943, -0.0906, -0.2321, 0.6056, 0.1189, 0.0340, -0.2207, -0.0453, 0.3339, 0.2377, -0.1641,
    0.3736, 0.2151, -0.2547, 0.0453, 0.1924, -0.1019, -0.0340, -0.2207, 0.3962, -0.4471, -0.2547,
    -0.2151, -0.3736, 0.0283, 0.1189, 0.0283, 0.0736, 0.0396, 0.1019, 0.0283, 0.0170, 0.2321,
    0.3509, -0.0226, -0.0226, 0.0736, 0.0283, 0.1641, -0.0906, 0.1811, 0.0226, 0.5716, -0.0396,
    -0.0509, -0.1641, -0.0509, 0.4132, -0.2604, 0.1019, -0.0283, -0.0340, 0.0453, 0.1472, -0.0057,
    0.2717, -0.2094, 0.3396, 0.0340, 0.1245, 0.2547, -0.5886, 0.2717, -0.0906, 0.1641, 0.0962,
    -0.0792, -0.0113, 0.2264, -0.0736, 0.3170, 0.0623, 0.0679, 0.0623, -0.0792, -0.2207, 0.1924,
    0.1245, -0.2773,
];
const REP_BIAS: [f64; 16] = [
    -0.0084, 0.0006, 0.0000, 0.0000, -0.0087, -0.0006, -0.0003, -0.0003, 0.0006, -0.0003, -0.0003,
    -0.0003, -0.0253, 0.0012, 0.0000, 0.0000,
];
const REP_GOLDEN: [f64; 16] = [
    3.8624, -2.9580, 4.3043, -1.2844, -1.5769, -2.7998, -0.1011, -3.4029, -1.0557, -7.1931,
    -1.4852, -0.4163, 1.7186, -0.6965, 0.3580, 2.7378,
];
