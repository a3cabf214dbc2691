// The bfloat16 versions of the direct conv kernels (conv_kernels.h): forward, input gradient and
// weight gradient, with the operands rounded to bfloat16 (round to nearest even) and every product
// summed in fp32 (AVX-512 BF16's vdpbf16ps, two products per lane per instruction). Internal to
// lane_nn: conv_kernels.cc calls them when kernels::set_bf16(true) is on. The bias gradient stays
// fp32 (a sum of dy, no products).
#pragma once

#include <cstddef>
#include <cstdint>

#include "core/nn/conv_kernels.h"

namespace lane::nn::kernels::bf16 {

// The build has the kernels (compiled with -mavx512bf16) and this CPU runs them.
bool available();

// bfloat16 nearest to f, ties to even (f finite): the rounding the kernels apply to operands.
inline uint16_t round(float f) {
  uint32_t u;
  __builtin_memcpy(&u, &f, 4);
  u += 0x7fffu + ((u >> 16) & 1u);
  return uint16_t(u >> 16);
}

// As conv_forward_direct / conv_backward_input_direct, in bfloat16. False (nothing written) when
// there is no bf16 kernel for g: forward needs Co 16 or 32 and k*C even; input gradient C 16 or
// 32 and Co even.
bool forward(const ConvGeom& g, const float* x, const float* w, const float* bias, float* y, std::ptrdiff_t b0,
             std::ptrdiff_t b1);
bool backward_input(const ConvGeom& g, const float* dy, const float* wt, float* dx, std::ptrdiff_t b0,
                    std::ptrdiff_t b1);
// As conv_backward_weights_direct, the products of pixel pairs (dy and the patch rounded to
// bfloat16) summed in fp32; db in fp32 as there. False (nothing written) unless Co is 16 or 32.
bool backward_weights(const ConvGeom& g, const float* x, const float* dy, float* dw, float* db, std::ptrdiff_t b0,
                      std::ptrdiff_t b1);

// Wide Linear layers (Linear<float>, y = b + W x: W out x in column-major, x in x n, y out x n)
// while the switch is on: the forward pass and the weight gradient with the operands rounded to
// bfloat16 and the products summed in fp32, as the conv kernels. The input and bias gradients
// stay fp32 (Linear::backward). Supported: this CPU runs the kernels, out a multiple of 32 and in
// even (narrower layers go through the conv kernels as a 1 x 1 conv).
bool linear_supported(std::ptrdiff_t in, std::ptrdiff_t out);
// wp (out * in / 2 values): the pairs (W[co][2 j], W[co][2 j + 1]), the forward kernel's weight.
void linear_pack_weights(int in, int out, const float* w, uint32_t* wp);
// Columns [b0, b1) of y.
void linear_forward(int in, int out, const uint32_t* wp, const float* x, const float* bias, float* y,
                    std::ptrdiff_t b0, std::ptrdiff_t b1);
// dw (out x in, the caller's accumulator) += dy x^T over columns [b0, b1).
void linear_backward_weights(int in, int out, const float* x, const float* dy, float* dw, std::ptrdiff_t b0,
                             std::ptrdiff_t b1);

}  // namespace lane::nn::kernels::bf16
