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

}  // namespace lane::nn::kernels::bf16
