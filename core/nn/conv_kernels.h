// Direct float kernels for the encoders' convolutions (any square kernel, valid padding, HWC,
// 8, 16 or 32 output channels), used by Conv2d<float> in place of im2col + GEMM, and by narrow
// Linear<float> layers as a 1 x 1 conv over their columns, when the build has AVX2 + FMA (16- and
// 32-channel ones in AVX-512 registers when the build has AVX-512: the same sums in the same
// order, so the same bits). They compute the same sums as the GEMM path in a different order (results agree to
// float rounding: tests/nn/test_layers.cc). Why: with 32 output channels the GEMM's M side is 32
// and its inputs (the im2col patches) are copies made for it; a kernel that keeps a few output
// pixels' 32 channels in registers and reads the image where it lies does no copy (docs/NN.md).
#pragma once

#include <cstddef>

namespace lane::nn::kernels {

struct ConvGeom {
  int H, W, C;    // input height, width, channels (HWC, channels fastest)
  int Ho, Wo, Co; // output
  int k, stride;  // square kernel, valid padding
  std::ptrdiff_t in_size() const { return std::ptrdiff_t(H) * W * C; }
  std::ptrdiff_t out_size() const { return std::ptrdiff_t(Ho) * Wo * Co; }
};

// True when this build has the direct kernels for this geometry (and they are enabled): the
// forward and weight-gradient kernels need Co in {8, 16, 32} and no padding; the input-gradient
// kernel also C in {8, 16, 32}.
bool conv_direct_supported(const ConvGeom& g, int pad);
bool conv_direct_input_supported(const ConvGeom& g);
// Process-wide switch (default on): off makes Conv2d<float> use im2col + GEMM, the reference path
// the tests and benchmarks compare against. Not to be flipped while kernels run.
void set_direct_conv(bool on);
// Process-wide switch (default off): bfloat16 operands with fp32 sums for the forward, input- and
// weight-gradient kernels where they exist (conv_kernels_bf16.h: 16 or 32 channels, AVX-512 BF16;
// and wide Linear layers' forward pass and weight gradient); each output then differs from the
// exact sum by at most about 2^-7 of sum |x w| (tests/nn). Returns false
// and stays off when this build or CPU has no BF16 kernels. Not to be flipped while kernels run.
bool set_bf16(bool on);
bool bf16_enabled();

// Samples [b0, b1): y[b](oy, ox, co) = bias[co] + sum_{ky, kx, c} x[b](oy*s + ky, ox*s + kx, c) *
// w[co + Co * ((ky*k + kx)*C + c)]  (w is Conv2d's (Co, k*k*C) column-major weight).
void conv_forward_direct(const ConvGeom& g, const float* x, const float* w, const float* bias, float* y,
                         std::ptrdiff_t b0, std::ptrdiff_t b1);

// Samples [b0, b1): dw[co + Co*kk] += sum over output pixels of dy(pixel, co) * patch(pixel)[kk];
// db[co] += sum dy(pixel, co). dw (Co x k*k*C), db (Co) are the caller's (per-thread) accumulators.
void conv_backward_weights_direct(const ConvGeom& g, const float* x, const float* dy, float* dw, float* db,
                                  std::ptrdiff_t b0, std::ptrdiff_t b1);

// Samples [b0, b1): dx[b] = the adjoint of the forward map applied to dy[b] (overwrites dx[b]).
// wt is the weight re-laid as [ky][kx][co][c] (conv_transpose_weights).
void conv_backward_input_direct(const ConvGeom& g, const float* dy, const float* wt, float* dx,
                                std::ptrdiff_t b0, std::ptrdiff_t b1);
// wt[((ky*k + kx)*Co + co)*C + c] = w[co + Co*((ky*k + kx)*C + c)]; wt holds k*k*Co*C floats.
void conv_transpose_weights(const ConvGeom& g, const float* w, float* wt);

}  // namespace lane::nn::kernels
