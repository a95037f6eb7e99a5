#!/bin/sh
# Rebuilds the TFLM outputs and fingerprints that ../tflm_kernel_cases.rs
# asserts: compiles oracle.cc against TensorFlow Lite Micro's own quantisation
# helpers, Prepare arithmetic and reference int8 kernels, and runs it.
#
# usage: run.sh <tflite-micro git repo> <gemmlowp git repo>
# (any clones of https://github.com/tensorflow/tflite-micro and
# https://github.com/google/gemmlowp holding the commits below). Needs g++.
set -eu
TFLM_COMMIT=90b983c2b3f1480642e040bbd2ddb37b998f3424
# The gemmlowp revision TFLM's Makefile downloads
# (tensorflow/lite/micro/tools/make/third_party_downloads.inc).
GEMMLOWP_COMMIT=719139ce755a0f31cbf1c37f7f98adcc7fc9f425
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
git -C "$1" archive "$TFLM_COMMIT" tensorflow/lite tensorflow/compiler | tar x
mkdir -p gemmlowp
git -C "$2" archive "$GEMMLOWP_COMMIT" fixedpoint internal | tar x -C gemmlowp
# micro_utils.cc includes memory_helpers.h only for TfLiteTypeSizeOf (used by
# EvalTensorBytes, never called here); the real header needs the flatbuffers
# schema, so a declaration stands in for it.
mkdir -p shim/tensorflow/lite/micro
cat > shim/tensorflow/lite/micro/memory_helpers.h <<'H'
#pragma once
#include <cstddef>
#include "tensorflow/lite/c/common.h"
namespace tflite {
TfLiteStatus TfLiteTypeSizeOf(TfLiteType type, size_t* size);
}
H
# fully_connected_test.cc's representative_64x16 arrays, verbatim.
t=tensorflow/lite/micro/kernels/fully_connected_test.cc
for a in input_data weights_data bias_data golden; do
  awk "/^const float representative_64x16_$a/,/};/" "$t"
done > representative.inc
L=tensorflow/lite
g++ -std=c++17 -O1 -DTF_LITE_STATIC_MEMORY -Ishim -I. -Igemmlowp \
  -Wno-deprecated-declarations -o oracle "$here/oracle.cc" \
  $L/kernels/kernel_util.cc $L/kernels/internal/quantization_util.cc \
  $L/kernels/internal/common.cc $L/kernels/internal/portable_tensor_utils.cc \
  $L/kernels/internal/runtime_shape.cc $L/micro/micro_utils.cc \
  $L/core/c/common.cc
./oracle
