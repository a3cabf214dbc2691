// How the direct conv kernels (conv_kernels.cc, conv_kernels_bf16.cc) cut a sample into register
// blocks, written once for every element type and vector width. Internal to lane_nn; no intrinsics.
#pragma once

#include <algorithm>
#include <cstddef>
#include <type_traits>
#include <vector>

#include "core/nn/conv_kernels.h"

namespace lane::nn::kernels {

// Runs blocks of NP, then of 3 (when NP > 3), then of 1 over [0, n): f(i, block) gets the block
// size as a std::integral_constant, so each size is its own unrolled kernel.
template <int NP, class F>
inline void for_blocks(int n, F&& f) {
  int i = 0;
  for (; i + NP <= n; i += NP) f(i, std::integral_constant<int, NP>{});
  if constexpr (NP > 3)
    for (; i + 3 <= n; i += 3) f(i, std::integral_constant<int, 3>{});
  for (; i < n; ++i) f(i, std::integral_constant<int, 1>{});
}

// Kernel rows per sweep of an output row: all k, unless the weight (bytes_per_weight each) exceeds
// 16 KB; then one, so that only one kernel row's slice of the weight is read per sweep (L1).
inline int forward_ky_step(const ConvGeom& g, int bytes_per_weight) {
  return std::ptrdiff_t(g.k) * g.k * g.C * g.Co * bytes_per_weight > (16 << 10) ? 1 : g.k;
}

// The forward pass of one sample: f(oy, ox, ky0, ky1, n) for each block of n output pixels
// (oy, ox .. ox + n - 1) and kernel rows [ky0, ky1).
template <int NP, class F>
void for_forward_blocks(const ConvGeom& g, int ky_step, F&& f) {
  for (int oy = 0; oy < g.Ho; ++oy)
    for (int ky0 = 0; ky0 < g.k; ky0 += ky_step) {
      const int ky1 = std::min(g.k, ky0 + ky_step);
      for_blocks<NP>(g.Wo, [&](int ox, auto n) { f(oy, ox, ky0, ky1, n); });
    }
}

// The input gradient of one sample, by gathering. Input pixels ix = px + s m of row iy (one x
// phase px at a time) are reached by tap (ky, kx) from output pixel (oy, ox) = ((iy - ky) / s,
// m - (kx - px) / s) when ky = iy, kx = px (mod s), so n consecutive ones see the same taps at n
// consecutive output pixels. f(n, taps, tap, opix, ipix) for each run of n such pixels that every
// tap reaching them reaches wholly: tap[i] = ky * k + kx of the i-th tap, opix[i] = oy * Wo + ox of
// its first output pixel, ipix = iy * W + ix of the first input pixel (the next is s further).
// Pixels near the edges, where a tap reaches only part of a run, go one at a time.
template <int NP, class F>
void for_dx_blocks(const ConvGeom& g, F&& f) {
  constexpr int N3 = NP > 3 ? 3 : 1;
  const int s = g.stride, k = g.k;
  thread_local std::vector<int> tap;  // per thread, allocated once: this runs once per sample
  thread_local std::vector<std::ptrdiff_t> opix;
  tap.resize(size_t(k) * k);
  opix.resize(size_t(k) * k);
  for (int iy = 0; iy < g.H; ++iy)
    for (int px = 0; px < std::min(s, g.W); ++px) {
      const int M = (g.W - px + s - 1) / s;
      // Taps valid for pixels [m0, m0 + n); false when some tap reaches only part of them.
      auto gather = [&](int m0, int n, int& taps) {
        taps = 0;
        for (int ky = iy % s; ky < k; ky += s) {
          const int oy = (iy - ky) / s;
          if (iy < ky || oy >= g.Ho) continue;
          for (int kx = px; kx < k; kx += s) {
            const int ox0 = m0 - (kx - px) / s;
            if (ox0 >= 0 && ox0 + n <= g.Wo) {
              tap[size_t(taps)] = ky * k + kx;
              opix[size_t(taps)] = std::ptrdiff_t(oy) * g.Wo + ox0;
              ++taps;
            } else if (ox0 + n > 0 && ox0 < g.Wo) {
              return false;
            }
          }
        }
        return true;
      };
      int taps = 0;
      for (int m0 = 0; m0 < M;) {
        const std::ptrdiff_t ipix = std::ptrdiff_t(iy) * g.W + px + std::ptrdiff_t(m0) * s;
        if (m0 + NP <= M && gather(m0, NP, taps)) {
          f(std::integral_constant<int, NP>{}, taps, tap.data(), opix.data(), ipix);
          m0 += NP;
        } else if (NP > 3 && m0 + 3 <= M && gather(m0, 3, taps)) {
          f(std::integral_constant<int, N3>{}, taps, tap.data(), opix.data(), ipix);
          m0 += N3;
        } else {
          gather(m0, 1, taps);  // one pixel: every tap is wholly valid or not
          f(std::integral_constant<int, 1>{}, taps, tap.data(), opix.data(), ipix);
          m0 += 1;
        }
      }
    }
}

}  // namespace lane::nn::kernels
