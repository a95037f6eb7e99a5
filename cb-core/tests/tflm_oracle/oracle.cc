// The oracle behind ../tflm_kernel_cases.rs (build and run it with run.sh).
//
// It quantises the int8 cases of TensorFlow Lite Micro's conv_test.cc,
// fully_connected_test.cc and leaky_relu_test.cc with TFLM's own helpers
// (micro_utils.h/.cc), derives the multipliers, padding and activation ranges
// with TFLM's own Prepare code (kernel_util.cc
// PopulateConvolutionQuantizationParams, GetQuantizedConvolutionMultipler,
// CalculateActivationRangeQuantized; padding.h ComputePaddingHeightWidth;
// quantization_util.cc QuantizeMultiplier), runs TFLM's reference int8
// kernels (ConvPerChannel, FullyConnected, FullyConnectedPerChannel,
// QuantizeLeakyRelu; MultiplyByQuantizedMultiplier from common.cc with
// gemmlowp), and prints each case's int8 output ("tflm") and tensor
// fingerprint.
//
// Where TFLM's Prepare code needs the MicroContext (CalculateOpDataFullyConnected's
// per-channel loop, CalculateOpDataLeakyRelu) its expressions are copied here
// verbatim; ScaleFromMinMax, ZeroPointFromMinMax and
// PackInt4ValuesDenselyInPlace are copied verbatim from test_helpers.{h,cc};
// the test data are copied from the test files. All of that is from
// https://github.com/tensorflow/tflite-micro at commit
// 90b983c2b3f1480642e040bbd2ddb37b998f3424, Copyright The TensorFlow Authors,
// licensed under the Apache License, Version 2.0
// (http://www.apache.org/licenses/LICENSE-2.0).
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <vector>

#include "tensorflow/lite/core/c/builtin_op_data.h"
#include "tensorflow/lite/core/c/common.h"
#include "tensorflow/lite/kernels/internal/portable_tensor_utils.h"
#include "tensorflow/lite/kernels/internal/quantization_util.h"
#include "tensorflow/lite/kernels/internal/reference/integer_ops/conv.h"
#include "tensorflow/lite/kernels/internal/reference/integer_ops/fully_connected.h"
#include "tensorflow/lite/kernels/internal/reference/leaky_relu.h"
#include "tensorflow/lite/kernels/kernel_util.h"
#include "tensorflow/lite/kernels/padding.h"
#include "tensorflow/lite/micro/micro_utils.h"

// micro_log and memory_helpers stubs: micro_utils.cc references them only on
// paths not taken here.
void MicroPrintf(const char* format, ...) {}
namespace tflite {
TfLiteStatus TfLiteTypeSizeOf(TfLiteType, size_t*) { return kTfLiteError; }
}  // namespace tflite

namespace {

tflite::RuntimeShape shape(std::initializer_list<int32_t> d) {
  std::vector<int32_t> v(d);
  return tflite::RuntimeShape(static_cast<int>(v.size()), v.data());
}

// ---- copied verbatim from tensorflow/lite/micro/test_helpers.{h,cc} ----
template <typename T>
inline float ScaleFromMinMax(const float min, const float max) {
  return (max - min) /
         static_cast<float>((std::numeric_limits<T>::max() * 1.0) -
                            std::numeric_limits<T>::min());
}
template <typename T>
inline int ZeroPointFromMinMax(const float min, const float max) {
  return static_cast<int>(std::numeric_limits<T>::min()) +
         static_cast<int>(roundf(-min / ScaleFromMinMax<T>(min, max)));
}
void PackInt4ValuesDenselyInPlace(uint8_t* src_buffer, int buffer_size) {
  for (int i = 0; i < buffer_size; ++i) {
    if (i % 2 == 0) {
      src_buffer[i / 2] = src_buffer[i] & 0x0F;
    } else {
      src_buffer[i / 2] |= src_buffer[i] << 4;
    }
  }
  memset(src_buffer + (buffer_size + 1) / 2, 0, buffer_size / 2);
}
// ------------------------------------------------------------------------

uint64_t fnv_bytes(uint64_t h, const void* p, size_t n) {
  const uint8_t* b = static_cast<const uint8_t*>(p);
  for (size_t i = 0; i < n; i++) {
    h ^= b[i];
    h *= 0x100000001b3ULL;
  }
  return h;
}
uint64_t fnv_i32(uint64_t h, const std::vector<int32_t>& v) {
  for (int32_t x : v) {
    uint8_t le[4] = {uint8_t(x), uint8_t(x >> 8), uint8_t(x >> 16),
                     uint8_t(x >> 24)};
    h = fnv_bytes(h, le, 4);
  }
  return h;
}
const uint64_t kFnvOffset = 0xcbf29ce484222325ULL;

void print_i8(const char* what, const std::vector<int8_t>& v) {
  printf("  %s = [", what);
  for (size_t i = 0; i < v.size(); i++) printf("%s%d", i ? ", " : "", v[i]);
  printf("]\n");
}
void print_i32(const char* what, const std::vector<int32_t>& v) {
  printf("  %s = [", what);
  for (size_t i = 0; i < v.size(); i++) printf("%s%d", i ? ", " : "", v[i]);
  printf("]\n");
}

TfLiteFloatArray* floats(std::vector<float>& v, std::vector<int>& store) {
  // TfLiteFloatArray: int size; float data[].
  store.assign(1 + v.size(), 0);
  store[0] = static_cast<int>(v.size());
  memcpy(&store[1], v.data(), v.size() * sizeof(float));
  return reinterpret_cast<TfLiteFloatArray*>(store.data());
}
TfLiteIntArray* ints(const std::vector<int>& v, std::vector<int>& store) {
  store.assign(1 + v.size(), 0);
  store[0] = static_cast<int>(v.size());
  for (size_t i = 0; i < v.size(); i++) store[1 + i] = v[i];
  return reinterpret_cast<TfLiteIntArray*>(store.data());
}

struct ConvCase {
  const char* name;
  int batch, in_h, in_w, in_c;
  const float* input;
  int out_c, k_h, k_w;
  const float* filter;  // nullptr: `filter_q` given directly
  const float* bias;    // nullptr: `bias_q` given directly
  float input_scale;
  int input_zp;
  float output_scale;
  int output_zp;
  TfLiteConvParams params;
  int out_h, out_w;  // the output tensor's dims (as in the test)
  const float* golden;
  float tolerance;
  // Filter quantisation: 0 = CreateSymmetricPerChannelQuantizedTensor
  // (int8 or int4 range), 1 = per-tensor CreateQuantizedTensor with
  // `per_tensor_filter_scale` and SymmetricQuantize bias with
  // `per_tensor_bias_scale`, 2 = already quantised filter/bias with given
  // per-channel scales (compressed case, decompressed).
  int filter_mode;
  TfLiteType weight_type;
  float per_tensor_filter_scale;
  float per_tensor_bias_scale;
  std::vector<int8_t> filter_q;
  std::vector<int32_t> bias_q;
  std::vector<float> given_scales;
  const int8_t* input_q_given;  // already int8 input (test data file)
  const int8_t* golden_q_given;
};

void run_conv(ConvCase& c) {
  const int in_n = c.batch * c.in_h * c.in_w * c.in_c;
  const int f_n = c.out_c * c.k_h * c.k_w * c.in_c;
  const int out_n = c.batch * c.out_h * c.out_w * c.out_c;
  std::vector<int8_t> input(in_n);
  if (c.input_q_given) {
    memcpy(input.data(), c.input_q_given, in_n);
  } else {
    tflite::Quantize(c.input, input.data(), in_n, c.input_scale, c.input_zp);
  }
  std::vector<int8_t> filter(f_n);
  std::vector<float> filter_scales(c.out_c);
  std::vector<int32_t> bias(c.out_c);
  std::vector<int> fdims_store;
  int fdims_v[] = {c.out_c, c.k_h, c.k_w, c.in_c};
  TfLiteIntArray* fdims =
      ints(std::vector<int>(fdims_v, fdims_v + 4), fdims_store);
  if (c.filter_mode == 0) {
    // CreateSymmetricPerChannelQuantizedTensor -> SignedSymmetricPerChannelQuantize.
    tflite::SignedSymmetricPerChannelQuantize(c.filter, fdims, 0, filter.data(),
                                              filter_scales.data(),
                                              c.weight_type);
    if (c.weight_type == kTfLiteInt4) {
      // CreateTensor packs int4 in place; Eval unpacks into int8.
      std::vector<int8_t> packed(filter);
      PackInt4ValuesDenselyInPlace(reinterpret_cast<uint8_t*>(packed.data()),
                                   f_n);
      std::vector<int8_t> unpacked(f_n);
      tflite::tensor_utils::UnpackDenseInt4IntoInt8(packed.data(), f_n,
                                                    unpacked.data());
      if (unpacked != filter) printf("  !! int4 round trip differs\n");
      filter = unpacked;
    }
    // CreatePerChannelQuantizedBiasTensor.
    std::vector<float> bias_scales(c.out_c);
    for (int i = 0; i < c.out_c; i++)
      bias_scales[i] = c.input_scale * filter_scales[i];
    tflite::SymmetricPerChannelQuantize<int32_t>(
        c.bias, bias.data(), c.out_c, c.out_c, bias_scales.data());
  } else if (c.filter_mode == 1) {
    tflite::Quantize(c.filter, filter.data(), f_n, c.per_tensor_filter_scale,
                     0);
    tflite::SymmetricQuantize(c.bias, bias.data(), c.out_c,
                              c.per_tensor_bias_scale);
    filter_scales.assign(1, c.per_tensor_filter_scale);
  } else {
    filter = c.filter_q;
    bias = c.bias_q;
    filter_scales = c.given_scales;
  }

  // Prepare, as conv_common.cc's CalculateOpDataConv does.
  TfLiteTensor in_t{}, f_t{}, b_t{}, o_t{};
  in_t.type = kTfLiteInt8;
  in_t.params = {c.input_scale, c.input_zp};
  std::vector<float> in_scales{c.input_scale};
  std::vector<int> s1, s2, s3, s4;
  TfLiteAffineQuantization in_q{floats(in_scales, s1), ints({c.input_zp}, s2),
                                0};
  in_t.quantization = {kTfLiteAffineQuantization, &in_q};
  f_t.type = kTfLiteInt8;
  f_t.dims = fdims;
  std::vector<int> fzp(filter_scales.size(), 0);
  TfLiteAffineQuantization f_q{floats(filter_scales, s3), ints(fzp, s4), 0};
  f_t.quantization = {kTfLiteAffineQuantization, &f_q};
  o_t.type = kTfLiteInt8;
  o_t.params = {c.output_scale, c.output_zp};
  std::vector<int32_t> mult(c.out_c), shift(c.out_c);
  int32_t scalar_mult;
  int scalar_shift;
  int32_t act_min, act_max;
  TfLiteContext ctx{};
  if (tflite::PopulateConvolutionQuantizationParams(
          &ctx, &in_t, &f_t, &b_t, &o_t, c.params.activation, &scalar_mult,
          &scalar_shift, &act_min, &act_max, mult.data(), shift.data(),
          c.out_c) != kTfLiteOk) {
    printf("  !! prepare failed\n");
  }
  int oh = 0, ow = 0;
  TfLitePaddingValues pad = tflite::ComputePaddingHeightWidth(
      c.params.stride_height, c.params.stride_width,
      c.params.dilation_height_factor, c.params.dilation_width_factor, c.in_h,
      c.in_w, c.k_h, c.k_w, c.params.padding, &oh, &ow);

  tflite::ConvParams op{};
  op.input_offset = -c.input_zp;
  op.weights_offset = 0;
  op.output_offset = c.output_zp;
  op.padding_values.height = pad.height;
  op.padding_values.width = pad.width;
  op.stride_height = c.params.stride_height;
  op.stride_width = c.params.stride_width;
  op.dilation_height_factor = c.params.dilation_height_factor;
  op.dilation_width_factor = c.params.dilation_width_factor;
  op.quantized_activation_min = act_min;
  op.quantized_activation_max = act_max;
  std::vector<int8_t> out(out_n);
  tflite::reference_integer_ops::ConvPerChannel(
      op, mult.data(), shift.data(),
      shape({c.batch, c.in_h, c.in_w, c.in_c}), input.data(),
      shape({c.out_c, c.k_h, c.k_w, c.in_c}), filter.data(),
      shape({c.out_c}), bias.data(),
      shape({c.batch, c.out_h, c.out_w, c.out_c}), out.data());

  std::vector<int8_t> golden(out_n);
  if (c.golden_q_given) {
    memcpy(golden.data(), c.golden_q_given, out_n);
  } else {
    tflite::Quantize(c.golden, golden.data(), out_n, c.output_scale,
                     c.output_zp);
  }
  int worst = 0;
  for (int i = 0; i < out_n; i++)
    worst = std::max(worst, std::abs(int(out[i]) - int(golden[i])));

  uint64_t h = kFnvOffset;
  h = fnv_bytes(h, input.data(), input.size());
  h = fnv_bytes(h, filter.data(), filter.size());
  h = fnv_i32(h, bias);
  h = fnv_i32(h, mult);
  h = fnv_i32(h, shift);
  printf("conv %s\n  computed out %dx%d (tensor %dx%d), pad h %d (+%d) w %d (+%d), act [%d, %d]\n",
         c.name, oh, ow, c.out_h, c.out_w, pad.height, pad.height_offset,
         pad.width, pad.width_offset, act_min, act_max);
  print_i8("filter", filter);
  print_i32("bias", bias);
  print_i32("multiplier", mult);
  print_i32("shift", shift);
  print_i8("tflm", out);
  print_i8("golden", golden);
  printf("  max |tflm - golden| = %d (test tolerance %g)\n  fingerprint = 0x%016llx\n",
         worst, c.tolerance, (unsigned long long)h);
}

struct FcCase {
  const char* name;
  int batches, accum, out_c;
  const float* input;
  const float* weights;
  const float* bias;  // nullptr: null bias
  float input_scale;
  int input_zp;
  float weights_scale;       // per tensor
  std::vector<float> scales;  // per channel (non-empty -> per channel)
  float output_scale;
  int output_zp;
  TfLiteFusedActivation act;
  TfLiteType weight_type;
  const float* golden;
  float tolerance;
};

void run_fc(FcCase& c) {
  const int in_n = c.batches * c.accum;
  const int w_n = c.out_c * c.accum;
  const int out_n = c.batches * c.out_c;
  std::vector<int8_t> input(in_n), weights(w_n);
  std::vector<int32_t> bias(c.bias ? c.out_c : 0);
  tflite::Quantize(c.input, input.data(), in_n, c.input_scale, c.input_zp);
  const bool per_channel = !c.scales.empty();
  if (per_channel) {
    // CreateSymmetricPerChannelQuantizedTensorWithoutScaleEstimation.
    tflite::SymmetricPerChannelQuantize<int8_t>(c.weights, weights.data(), w_n,
                                                c.out_c, c.scales.data());
    if (c.bias) {
      // CreatePerChannelQuantizedBiasTensor.
      std::vector<float> bs(c.out_c);
      for (int i = 0; i < c.out_c; i++) bs[i] = c.input_scale * c.scales[i];
      tflite::SymmetricPerChannelQuantize<int32_t>(c.bias, bias.data(), c.out_c,
                                                   c.out_c, bs.data());
    }
  } else {
    // CreateQuantizedTensor (Quantize, int8 clamp), then packed for int4.
    tflite::Quantize(c.weights, weights.data(), w_n, c.weights_scale, 0);
    if (c.weight_type == kTfLiteInt4) {
      std::vector<int8_t> packed(weights);
      PackInt4ValuesDenselyInPlace(reinterpret_cast<uint8_t*>(packed.data()),
                                   w_n);
      std::vector<int8_t> unpacked(w_n);
      tflite::tensor_utils::UnpackDenseInt4IntoInt8(packed.data(), w_n,
                                                    unpacked.data());
      if (unpacked != weights) printf("  !! int4 round trip differs\n");
      weights = unpacked;
    }
    if (c.bias) {
      // CreateQuantizedBiasTensor.
      float bias_scale = c.input_scale * c.weights_scale;
      tflite::SymmetricQuantize(c.bias, bias.data(), c.out_c, bias_scale);
    }
  }
  // Prepare, as fully_connected_common.cc's CalculateOpDataFullyConnected.
  TfLiteTensor in_t{}, f_t{}, b_t{}, o_t{};
  in_t.type = kTfLiteInt8;
  in_t.params = {c.input_scale, c.input_zp};
  f_t.type = kTfLiteInt8;
  f_t.params = {c.weights_scale, 0};
  b_t.type = kTfLiteInt32;
  b_t.params = {c.input_scale * c.weights_scale, 0};
  o_t.type = kTfLiteInt8;
  o_t.params = {c.output_scale, c.output_zp};
  TfLiteContext ctx{};
  std::vector<int32_t> mult(c.out_c), shift(c.out_c);
  int32_t act_min, act_max;
  if (per_channel) {
    for (int i = 0; i < c.out_c; ++i) {
      const float scale = c.scales[i];
      const double filter_scale = static_cast<double>(scale);
      const double effective_output_scale =
          static_cast<double>(c.input_scale) * filter_scale /
          static_cast<double>(c.output_scale);
      int32_t significand;
      int channel_shift;
      tflite::QuantizeMultiplier(effective_output_scale, &significand,
                                 &channel_shift);
      mult[i] = significand;
      shift[i] = channel_shift;
    }
  } else {
    double real_multiplier = 0.0;
    if (tflite::GetQuantizedConvolutionMultipler(
            &ctx, &in_t, &f_t, c.bias ? &b_t : nullptr, &o_t,
            &real_multiplier) != kTfLiteOk)
      printf("  !! multiplier check failed\n");
    int s;
    tflite::QuantizeMultiplier(real_multiplier, &mult[0], &s);
    for (int i = 0; i < c.out_c; i++) {
      mult[i] = mult[0];
      shift[i] = s;
    }
  }
  tflite::CalculateActivationRangeQuantized(&ctx, c.act, &o_t, &act_min,
                                            &act_max);
  tflite::FullyConnectedParams op{};
  op.input_offset = -c.input_zp;
  op.weights_offset = 0;
  op.output_offset = c.output_zp;
  op.output_multiplier = mult[0];
  op.output_shift = shift[0];
  op.quantized_activation_min = act_min;
  op.quantized_activation_max = act_max;
  std::vector<int8_t> out(out_n);
  tflite::RuntimeShape is = shape({c.batches, c.accum}),
      fs = shape({c.out_c, c.accum}), bs = shape({c.out_c}),
      os = shape({c.batches, c.out_c});
  const int32_t* bp = c.bias ? bias.data() : nullptr;
  if (per_channel) {
    std::vector<int> ishift(shift.begin(), shift.end());
    tflite::reference_integer_ops::FullyConnectedPerChannel(
        op, mult.data(), ishift.data(), is, input.data(), fs, weights.data(),
        bs, bp, os, out.data());
  } else {
    tflite::reference_integer_ops::FullyConnected(
        op, is, input.data(), fs, weights.data(), bs, bp, os, out.data());
  }
  std::vector<int8_t> golden(out_n);
  tflite::Quantize(c.golden, golden.data(), out_n, c.output_scale,
                   c.output_zp);
  int worst = 0;
  for (int i = 0; i < out_n; i++)
    worst = std::max(worst, std::abs(int(out[i]) - int(golden[i])));
  uint64_t h = kFnvOffset;
  h = fnv_bytes(h, input.data(), input.size());
  h = fnv_bytes(h, weights.data(), weights.size());
  h = fnv_i32(h, bias);
  h = fnv_i32(h, mult);
  h = fnv_i32(h, shift);
  printf("fc %s\n  act [%d, %d]\n", c.name, act_min, act_max);
  print_i32("multiplier", mult);
  print_i32("shift", shift);
  print_i32("bias", bias);
  print_i8("tflm", out);
  print_i8("golden", golden);
  printf("  max |tflm - golden| = %d (test tolerance %g)\n  fingerprint = 0x%016llx\n",
         worst, c.tolerance, (unsigned long long)h);
}

void run_leaky(const char* name, const float* in, const float* expect, int n,
               float alpha, float scale, int zp, float tolerance) {
  std::vector<int8_t> input(n), out(n);
  tflite::Quantize(in, input.data(), n, scale, zp);
  // CalculateOpDataLeakyRelu (leaky_relu_common.cc), input and output share
  // scale and zero point in these tests.
  int32_t m_alpha, m_id;
  int s_alpha, s_id;
  double alpha_multiplier = static_cast<double>(scale * alpha / scale);
  tflite::QuantizeMultiplier(alpha_multiplier, &m_alpha, &s_alpha);
  double identity_multiplier = static_cast<double>(scale / scale);
  tflite::QuantizeMultiplier(identity_multiplier, &m_id, &s_id);
  tflite::LeakyReluParams op{};
  op.input_offset = zp;
  op.output_offset = zp;
  op.output_multiplier_alpha = m_alpha;
  op.output_shift_alpha = s_alpha;
  op.output_multiplier_identity = m_id;
  op.output_shift_identity = s_id;
  tflite::reference_ops::QuantizeLeakyRelu<int8_t>(
      op, shape({n}), input.data(), shape({n}),
      out.data());
  std::vector<float> deq(n);
  tflite::Dequantize(out.data(), n, scale, zp, deq.data());
  float worst = 0;
  for (int i = 0; i < n; i++) worst = std::max(worst, std::fabs(deq[i] - expect[i]));
  uint64_t h = kFnvOffset;
  h = fnv_bytes(h, input.data(), input.size());
  h = fnv_i32(h, {m_id, s_id, m_alpha, s_alpha});
  printf("leaky %s\n  scale %.9g zp %d identity (%d, %d) alpha (%d, %d)\n", name,
         scale, zp, m_id, s_id, m_alpha, s_alpha);
  print_i8("input", input);
  print_i8("tflm", out);
  printf("  max |dequantised - expected| = %.9g (test tolerance %.9g)\n  fingerprint = 0x%016llx\n",
         worst, tolerance, (unsigned long long)h);
}

}  // namespace

// ----- data, from conv_test.cc / fully_connected_test.cc / leaky_relu_test.cc
namespace conv {
const float kInputData[16] = {1, 1, 1, 1, 2, 2, 2, 2, 1, 2, 3, 4, 1, 2, 3, 4};
const float kFilterData[12] = {1, 2, 3, 4, -1, 1, -1, 1, -1, -1, 1, 1};
const float kBiasData[3] = {1, 2, 3};
const float kGoldenData[12] = {18, 2, 5, 18, 2, 5, 17, 4, 3, 37, 4, 3};
const float kInputDataQ1[12] = {3, 2, 1, -1, -2, -3, 4, 3, 2, -2, -3, -4};
const float kGoldenDataQ1[4] = {31, 64, -57, -46};
const float relu6_bias[3] = {1, 2, -3};
const float relu6_golden[12] = {6, 2, 0, 6, 2, 0, 6, 4, 0, 6, 4, 0};
const float k1x1_golden[12] = {11, 2, 3, 21, 2, 3, 31, 4, 7, 31, 4, 7};
const float k1x1_relu6_golden[12] = {6, 2, 0, 6, 2, 0, 6, 4, 1, 6, 4, 1};
// testdata/conv_test_data.cc
const int8_t kConvFilter1x3x3x1[9] = {22, -98, 78, -127, 101, 47, 87, 12, -15};
const int8_t kConvInput1x5x5x1[25] = {-128, -111, -95, -79, -63, -47, -31,
                                      -15,  1,    17,  33,  49,  65,  81,
                                      97,   113,  127, 100, 80,  60,  40,
                                      20,   0,    -20, -40};
const int8_t kConvGoldenOutput5x5InputPaddingSame3x3[9] = {-6, 25, 30, 58, 76,
                                                           7,  50, -11, -59};
}  // namespace conv

namespace fc {
const float simple_input_data[] = {1, 2, 3, 4, 5, 6, 7, 8,  -9, -10,
                                   1, 2, 3, 4, 5, 6, 7, -8, 9,  -10};
const float simple_weights_data[] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10,
                                     1, 2, 3, 4, 5, 6, 7, 8, 9, 10,
                                     1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
const float simple_bias_data[] = {1, 2, 3};
const float simple_int4_weights_data[] = {-2, -1, 0, 1, 2, 3, 4, 5, 6, 7,
                                          -2, -1, 0, 1, 2, 3, 4, 5, 6, 7,
                                          -2, -1, 0, 1, 2, 3, 4, 5, 6, 7};
const float simple_golden_null_bias_int4_weights[] = {-28, -28, -28, 0, 0, 0};
const float simple_golden[] = {24, 25, 26, 58, 59, 60};
const float simple_golden_null_bias[] = {23, 23, 23, 57, 57, 57};
const float relu_weights_data[] = {1,  2,  3,  4,  5,  6,  7,  8,  9,  10,
                                   -1, -2, -3, -4, -5, -6, -7, -8, -9, -10,
                                   1,  2,  3,  4,  5,  6,  7,  8,  9,  10};
const float relu_bias_data[] = {1, -2, 3};
const float relu_golden[] = {24, 0, 26, 58, 0, 60};
#include "representative.inc"
}  // namespace fc

int main() {
  using namespace conv;
  const TfLiteConvParams common{kTfLitePaddingValid, 2, 2, kTfLiteActNone,
                                1, 1, kTfLiteNoType};
  std::vector<ConvCase> cases;
  {
    ConvCase c{};
    c.name = "SimpleTestQuantizedPerChannel";
    c.batch = 2; c.in_h = 2; c.in_w = 4; c.in_c = 1; c.input = kInputData;
    c.out_c = 3; c.k_h = 2; c.k_w = 2; c.filter = kFilterData; c.bias = kBiasData;
    c.input_scale = 0.5f; c.input_zp = 0; c.output_scale = 1.0f; c.output_zp = 0;
    c.params = common; c.out_h = 1; c.out_w = 2; c.golden = kGoldenData;
    c.tolerance = 1.0f; c.filter_mode = 0; c.weight_type = kTfLiteNoType;
    cases.push_back(c);
    c.name = "SimpleTestQuantized4bitPerChannel";
    c.weight_type = kTfLiteInt4;
    cases.push_back(c);
  }
  {
    ConvCase c{};
    c.name = "SimpleTestQuantizedPerChannelCompressed";
    c.batch = 1; c.in_h = 2; c.in_w = 3; c.in_c = 2; c.input = kInputDataQ1;
    c.out_c = 2; c.k_h = 2; c.k_w = 2;
    c.input_scale = 0.5f; c.input_zp = -1; c.output_scale = 0.5f; c.output_zp = -1;
    c.params = {kTfLitePaddingValid, 1, 1, kTfLiteActNone, 1, 1, kTfLiteNoType};
    c.out_h = 1; c.out_w = 2; c.golden = kGoldenDataQ1; c.tolerance = 1e-5f;
    c.filter_mode = 2;
    // Value tables quantised by SymmetricPerChannelQuantize with scales {1, 2},
    // then looked up with the 3-bit indices of kBinQuantFilterDataQ1
    // (MSB first: 0 1 2 3 2 3 4 5 | 6 7 4 5 2 3 0 1).
    const float table[16] = {1, 2, 3, 4, 5, 6, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8};
    float scales[2] = {1.0f, 2.0f};
    int8_t qt[16];
    tflite::SymmetricPerChannelQuantize(table, qt, 16, 2, scales);
    const int idx[16] = {0, 1, 2, 3, 2, 3, 4, 5, 6, 7, 4, 5, 2, 3, 0, 1};
    for (int i = 0; i < 16; i++) c.filter_q.push_back(qt[(i / 8) * 8 + idx[i]]);
    // Bias value table: SymmetricPerChannelQuantize(kBiasDataQ1, 0.5 * {1, 2}),
    // 1-bit indices all 0 (one entry per channel).
    const float bias_f[2] = {3, -2};
    float bscales[2] = {0.5f * 1.0f, 0.5f * 2.0f};
    int32_t bq[2];
    tflite::SymmetricPerChannelQuantize(bias_f, bq, 2, 2, bscales);
    c.bias_q = {bq[0], bq[1]};
    c.given_scales = {1.0f, 2.0f};
    cases.push_back(c);
  }
  {
    ConvCase c{};
    c.name = "SimpleTestQuantizedPerChannelRelu6";
    c.batch = 2; c.in_h = 2; c.in_w = 4; c.in_c = 1; c.input = kInputData;
    c.out_c = 3; c.k_h = 2; c.k_w = 2; c.filter = kFilterData; c.bias = relu6_bias;
    c.input_scale = 0.023529f; c.input_zp = -128; c.output_scale = 0.023529f;
    c.output_zp = -128; c.params = common; c.out_h = 1; c.out_w = 2;
    c.golden = relu6_golden; c.tolerance = 1.0f; c.filter_mode = 0;
    c.weight_type = kTfLiteNoType;
    cases.push_back(c);
  }
  {
    ConvCase c{};
    c.name = "Kernel1x1QuantizedPerChannel";
    c.batch = 1; c.in_h = 2; c.in_w = 2; c.in_c = 4; c.input = kInputData;
    c.out_c = 3; c.k_h = 1; c.k_w = 1; c.filter = kFilterData; c.bias = kBiasData;
    c.input_scale = 0.5f; c.input_zp = 0; c.output_scale = 1.0f; c.output_zp = 0;
    c.params = {kTfLitePaddingValid, 1, 1, kTfLiteActNone, 1, 1, kTfLiteNoType};
    c.out_h = 2; c.out_w = 2; c.golden = k1x1_golden; c.tolerance = 1.0f;
    c.filter_mode = 0; c.weight_type = kTfLiteNoType;
    cases.push_back(c);
    c.name = "Kernel1x1QuantizedPerChannelRelu6";
    c.bias = relu6_bias;
    c.input_scale = 0.023529f; c.input_zp = -128; c.output_scale = 0.023529f;
    c.output_zp = -128;
    c.params = {kTfLitePaddingValid, 1, 1, kTfLiteActRelu6, 1, 1, kTfLiteNoType};
    c.golden = k1x1_relu6_golden;
    cases.push_back(c);
  }
  {
    ConvCase c{};
    c.name = "BroadcastPerLayerQuantizationToPerChannelShouldMatchGolden";
    c.batch = 2; c.in_h = 2; c.in_w = 4; c.in_c = 1; c.input = kInputData;
    c.out_c = 3; c.k_h = 2; c.k_w = 2; c.filter = kFilterData; c.bias = kBiasData;
    c.input_scale = 1.0f; c.input_zp = 0; c.output_scale = 1.0f; c.output_zp = 0;
    c.params = common; c.out_h = 1; c.out_w = 2; c.golden = kGoldenData;
    c.tolerance = 1e-5f; c.filter_mode = 1; c.per_tensor_filter_scale = 1.0f;
    c.per_tensor_bias_scale = 1.0f * 1.0f;  // input_scale * output_scale
    cases.push_back(c);
  }
  {
    ConvCase c{};
    c.name = "Int8Filter1x3x3x1ShouldMatchGoldenOddInputPaddingSame";
    c.batch = 1; c.in_h = 5; c.in_w = 5; c.in_c = 1;
    c.input_q_given = kConvInput1x5x5x1;
    c.out_c = 1; c.k_h = 3; c.k_w = 3;
    c.input_scale = 0.00392120517f; c.input_zp = -128;
    c.output_scale = 0.00627814838f; c.output_zp = -7;
    c.params = common; c.params.padding = kTfLitePaddingSame;
    c.out_h = 3; c.out_w = 3;
    c.golden_q_given = kConvGoldenOutput5x5InputPaddingSame3x3;
    c.tolerance = 1.0f; c.filter_mode = 2;
    c.filter_q.assign(kConvFilter1x3x3x1, kConvFilter1x3x3x1 + 9);
    c.bias_q = {0};
    c.given_scales = {0.00448552053f};
    cases.push_back(c);
  }
  for (auto& c : cases) run_conv(c);

  using namespace fc;
  std::vector<FcCase> fcs;
  {
    FcCase c{};
    c.name = "SimpleTestQuantizedInt8";
    c.batches = 2; c.accum = 10; c.out_c = 3; c.input = simple_input_data;
    c.weights = simple_weights_data; c.bias = simple_bias_data;
    c.input_scale = 1.0f; c.input_zp = -1; c.weights_scale = 1.0f;
    c.output_scale = 0.5f; c.output_zp = -1; c.act = kTfLiteActNone;
    c.weight_type = kTfLiteNoType; c.golden = simple_golden; c.tolerance = 0;
    fcs.push_back(c);
    c.name = "SimpleTest4DInputQuantizedInt8";  // same tensors, 4-D input dims
    fcs.push_back(c);
    c.name = "SimpleTestQuantizedInt8Relu";
    c.input_zp = -1; c.output_zp = -128; c.act = kTfLiteActRelu;
    c.weights = relu_weights_data; c.bias = relu_bias_data; c.golden = relu_golden;
    fcs.push_back(c);
    c.name = "SimpleTestQuantizedInt8NullBias";
    c.weights = simple_weights_data; c.bias = nullptr; c.output_zp = -1;
    c.act = kTfLiteActNone; c.golden = simple_golden_null_bias;
    fcs.push_back(c);
    c.name = "SimpleTestQuantizedInt4Weights";
    c.weights = simple_int4_weights_data; c.weight_type = kTfLiteInt4;
    c.golden = simple_golden_null_bias_int4_weights;
    fcs.push_back(c);
  }
  {
    FcCase c{};
    c.name = "SimpleTestQuantizedPerChannelInt8";
    c.batches = 2; c.accum = 10; c.out_c = 3; c.input = simple_input_data;
    c.weights = simple_weights_data; c.bias = simple_bias_data;
    c.input_scale = 0.5f; c.input_zp = -1; c.scales = {0.2f, 0.25f, 0.5f};
    c.output_scale = 1.0f; c.output_zp = -1; c.act = kTfLiteActNone;
    c.weight_type = kTfLiteNoType; c.golden = simple_golden; c.tolerance = 1.0f;
    fcs.push_back(c);
  }
  {
    FcCase c{};
    c.name = "Representative1x64Input1x16OutputQuantizedInt8";
    c.batches = 1; c.accum = 64; c.out_c = 16;
    c.input = representative_64x16_input_data;
    c.weights = representative_64x16_weights_data;
    c.bias = representative_64x16_bias_data;
    c.input_scale = 0.051445f; c.input_zp = -128; c.weights_scale = 0.005660f;
    c.output_scale = 0.069785f; c.output_zp = -9; c.act = kTfLiteActNone;
    c.weight_type = kTfLiteNoType; c.golden = representative_64x16_golden;
    c.tolerance = 0;
    fcs.push_back(c);
  }
  for (auto& c : fcs) run_fc(c);

  {
    const float in[] = {0.0f, 1.0f, 3.0f, 1.0f, -1.0f, -2.0f};
    const float ex[] = {0.0f, 1.0f, 3.0f, 1.0f, -0.5f, -1.0f};
    run_leaky("QuantizedActivationsOpTestLeakyReluInt8_1", in, ex, 6, 0.5f,
              0.1f, 0, 2 * (1. / 256));
  }
  {
    const float in[] = {-5.0f, -4.6f, -4.2f, -3.8f, -3.4f, -3.0f, -2.6f,
                        -2.2f, -1.8f, -1.4f, -1.0f, -0.6f, -0.2f, 0.2f,
                        0.6f,  1.0f,  1.4f,  1.8f,  2.2f,  2.6f,  3.0f,
                        3.4f,  3.8f,  4.2f,  4.6f};
    const float ex[] = {-0.50f, -0.46f, -0.42f, -0.38f, -0.34f, -0.30f, -0.26f,
                        -0.22f, -0.18f, -0.14f, -0.10f, -0.06f, -0.02f, 0.20f,
                        0.60f,  1.00f,  1.40f,  1.80f,  2.20f,  2.60f,  3.00f,
                        3.40f,  3.80f,  4.20f,  4.60f};
    constexpr float kMin = -1;
    constexpr float kMax = std::numeric_limits<int8_t>::max() /
                           static_cast<float>(std::numeric_limits<int8_t>::max() + 1);
    constexpr float kDataMin = 5 * kMin;
    constexpr float kDataMax = 5 * kMax;
    float scale = ScaleFromMinMax<int8_t>(kDataMin, kDataMax);
    int zp = ZeroPointFromMinMax<int8_t>(kDataMin, kDataMax);
    run_leaky("QuantizedActivationsOpTestLeakyReluInt8_2", in, ex, 25, 0.1f,
              scale, zp, 2 * (1. / 256) * 5);
  }
  return 0;
}
