#include "core/nn/conv_kernels.h"

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <cstring>
#include <vector>

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define LANE_CONV_DIRECT 1
#endif

namespace lane::nn::kernels {

using Idx = std::ptrdiff_t;

namespace {
std::atomic<bool> g_direct{true};
}

void set_direct_conv(bool on) { g_direct = on; }

#ifdef LANE_CONV_DIRECT

namespace {

// One register block: NP output pixels x 8V output channels (Co = 8V: the weight's and the
// output's pixel stride), kernel rows [ky0, ky1). The accumulators start from y (ky0 > 0) or
// the bias. NP * V <= 12 accumulators + V weight vectors fit the 16 AVX2 registers.
template <int V, int NP>
inline void forward_block(const float* x0, Idx row, Idx pstride, int kC, int ky0, int ky1, const float* w,
                          const __m256* bias, float* y) {
  constexpr int Co = 8 * V;
  __m256 acc[NP][V];
  for (int p = 0; p < NP; ++p)
    for (int v = 0; v < V; ++v) acc[p][v] = ky0 == 0 ? bias[v] : _mm256_loadu_ps(y + p * Co + 8 * v);
  for (int ky = ky0; ky < ky1; ++ky) {
    const float* r = x0 + ky * row;
    const float* wk = w + Idx(ky) * kC * Co;
    for (int j = 0; j < kC; ++j) {
      __m256 wv[V];
      for (int v = 0; v < V; ++v) wv[v] = _mm256_loadu_ps(wk + Idx(j) * Co + 8 * v);
      for (int p = 0; p < NP; ++p) {
        const __m256 xs = _mm256_broadcast_ss(r + p * pstride + j);
        for (int v = 0; v < V; ++v) acc[p][v] = _mm256_fmadd_ps(xs, wv[v], acc[p][v]);
      }
    }
  }
  for (int p = 0; p < NP; ++p)
    for (int v = 0; v < V; ++v) _mm256_storeu_ps(y + p * Co + 8 * v, acc[p][v]);
}

// All Co channels of 3 pixels per block (Co 32; 16 and 8: 6 and 12 pixels). When the whole
// weight does not fit L1 (k*k*C*Co floats > 16 KB: the 32-channel convs after the first), an
// output row is swept once per kernel row, so only that row's slice of the weight is read.
template <int V>
void forward_v(const ConvGeom& g, const float* x, const float* w, const float* bias, float* y, Idx b0, Idx b1) {
  constexpr int NP = V >= 4 ? 3 : 12 / V;
  constexpr Idx Co = 8 * V;
  const Idx row = Idx(g.W) * g.C, pstride = Idx(g.stride) * g.C;
  const int kC = g.k * g.C;
  const int ky_step = Idx(g.k) * kC * Co * Idx(sizeof(float)) > (16 << 10) ? 1 : g.k;
  __m256 bv[V];
  for (int v = 0; v < V; ++v) bv[v] = _mm256_loadu_ps(bias + 8 * v);
  for (Idx b = b0; b < b1; ++b) {
    const float* xb = x + b * g.in_size();
    float* yb = y + b * g.out_size();
    for (int oy = 0; oy < g.Ho; ++oy) {
      const float* xr = xb + Idx(oy) * g.stride * row;
      float* yr = yb + Idx(oy) * g.Wo * Co;
      for (int ky0 = 0; ky0 < g.k; ky0 += ky_step) {
        const int ky1 = std::min(g.k, ky0 + ky_step);
        int ox = 0;
        for (; ox + NP <= g.Wo; ox += NP)
          forward_block<V, NP>(xr + ox * pstride, row, pstride, kC, ky0, ky1, w, bv, yr + ox * Co);
        for (; ox < g.Wo; ++ox) forward_block<V, 1>(xr + ox * pstride, row, pstride, kC, ky0, ky1, w, bv, yr + ox * Co);
      }
    }
  }
}

// Offsets of a patch's k*k*C values from its origin, in the order of the weight's columns.
std::vector<Idx> patch_offsets(const ConvGeom& g) {
  std::vector<Idx> o;
  o.reserve(size_t(g.k) * g.k * g.C);
  for (int ky = 0; ky < g.k; ++ky)
    for (int kx = 0; kx < g.k; ++kx)
      for (int c = 0; c < g.C; ++c) o.push_back((Idx(ky) * g.W + kx) * g.C + c);
  return o;
}

// dW rows [kk0, kk0 + KB) over a tile of output pixels: accumulators stay in registers for the tile.
template <int V, int KB>
inline void dw_block(const float* xb, const Idx* origin, const float* dy, int n, const Idx* off, float* dw) {
  constexpr int Co = 8 * V;
  __m256 acc[KB][V];
  for (int r = 0; r < KB; ++r)
    for (int v = 0; v < V; ++v) acc[r][v] = _mm256_loadu_ps(dw + Idx(r) * Co + 8 * v);
  for (int p = 0; p < n; ++p) {
    __m256 d[V];
    for (int v = 0; v < V; ++v) d[v] = _mm256_loadu_ps(dy + Idx(p) * Co + 8 * v);
    const float* xp = xb + origin[p];
    for (int r = 0; r < KB; ++r) {
      const __m256 xs = _mm256_broadcast_ss(xp + off[r]);
      for (int v = 0; v < V; ++v) acc[r][v] = _mm256_fmadd_ps(xs, d[v], acc[r][v]);
    }
  }
  for (int r = 0; r < KB; ++r)
    for (int v = 0; v < V; ++v) _mm256_storeu_ps(dw + Idx(r) * Co + 8 * v, acc[r][v]);
}

template <int V>
void backward_weights_v(const ConvGeom& g, const float* x, const float* dy, float* dw, float* db, Idx b0, Idx b1) {
  constexpr int Co = 8 * V, KB = V >= 4 ? 3 : 12 / V;
  constexpr int kTile = 128;  // output pixels per tile: their dy (16 KB at Co 32) and x lines stay in L1
  const std::vector<Idx> off = patch_offsets(g);
  const int K = int(off.size());
  const Idx P = Idx(g.Ho) * g.Wo;
  Idx origin[kTile];
  __m256 bacc[V];
  for (int v = 0; v < V; ++v) bacc[v] = _mm256_loadu_ps(db + 8 * v);
  for (Idx b = b0; b < b1; ++b) {
    const float* xb = x + b * g.in_size();
    const float* dyb = dy + b * g.out_size();
    for (Idx p0 = 0; p0 < P; p0 += kTile) {
      const int n = int(std::min<Idx>(kTile, P - p0));
      for (int i = 0; i < n; ++i) {
        const Idx p = p0 + i, oy = p / g.Wo, ox = p % g.Wo;
        origin[i] = (oy * g.stride * g.W + ox * g.stride) * g.C;
        for (int v = 0; v < V; ++v) bacc[v] = _mm256_add_ps(bacc[v], _mm256_loadu_ps(dyb + (p0 + i) * Co + 8 * v));
      }
      const float* dyt = dyb + p0 * Co;
      int kk = 0;
      for (; kk + KB <= K; kk += KB) dw_block<V, KB>(xb, origin, dyt, n, off.data() + kk, dw + Idx(kk) * Co);
      for (; kk < K; ++kk) dw_block<V, 1>(xb, origin, dyt, n, off.data() + kk, dw + Idx(kk) * Co);
    }
  }
  for (int v = 0; v < V; ++v) _mm256_storeu_ps(db + 8 * v, bacc[v]);
}

// dx by gathering: each input pixel's C channels are summed in registers over every tap that
// reaches it, sum_{taps} wt[tap] (Co x C)^T dy(oy, ox), and stored once (no zero fill, no
// read-modify-write per tap). NP input pixels of one row with the same x parity (ix, ix + s, ...)
// see the same taps at NP consecutive output pixels, so their dy is read as one run.
template <int VC, int NP>
inline void dx_gather_block(const float* const* wk, const float* const* dr, int taps, int Co, float* t, Idx tstride) {
  constexpr int C = 8 * VC;
  __m256 acc[NP][VC];
  for (int p = 0; p < NP; ++p)
    for (int v = 0; v < VC; ++v) acc[p][v] = _mm256_setzero_ps();
  for (int i = 0; i < taps; ++i) {
    const float* w = wk[i];
    const float* d = dr[i];
    for (int co = 0; co < Co; ++co) {
      __m256 wv[VC];
      for (int v = 0; v < VC; ++v) wv[v] = _mm256_loadu_ps(w + Idx(co) * C + 8 * v);
      for (int p = 0; p < NP; ++p) {
        const __m256 ds = _mm256_broadcast_ss(d + p * Co + co);
        for (int v = 0; v < VC; ++v) acc[p][v] = _mm256_fmadd_ps(ds, wv[v], acc[p][v]);
      }
    }
  }
  for (int p = 0; p < NP; ++p)
    for (int v = 0; v < VC; ++v) _mm256_storeu_ps(t + p * tstride + 8 * v, acc[p][v]);
}

template <int VC>
void backward_input_v(const ConvGeom& g, const float* dy, const float* wt, float* dx, Idx b0, Idx b1) {
  constexpr int C = 8 * VC, NP = VC >= 4 ? 3 : 12 / VC;
  const int s = g.stride, k = g.k, Co = g.Co;
  const Idx tstride = Idx(s) * C;  // between input pixels ix and ix + s
  std::vector<const float*> wk(size_t(k) * k), dr(size_t(k) * k);
  for (Idx b = b0; b < b1; ++b) {
    float* dxb = dx + b * g.in_size();
    const float* dyb = dy + b * g.out_size();
    for (int iy = 0; iy < g.H; ++iy)
      for (int px = 0; px < std::min(s, g.W); ++px) {
        // Input pixels ix = px + s m of this row; tap (ky, kx) reaches them from output pixel
        // (oy, ox) = ((iy - ky) / s, m - (kx - px) / s) when ky = iy, kx = px (mod s).
        const int M = (g.W - px + s - 1) / s;
        float* trow = dxb + (Idx(iy) * g.W + px) * C;
        // Taps valid for pixels [m0, m0 + n); false when some tap reaches only part of them.
        auto gather_taps = [&](int m0, int n, int& taps) {
          taps = 0;
          for (int ky = iy % s; ky < k; ky += s) {
            const int oy = (iy - ky) / s;
            if (iy < ky || oy >= g.Ho) continue;
            for (int kx = px; kx < k; kx += s) {
              const int ox0 = m0 - (kx - px) / s;
              if (ox0 >= 0 && ox0 + n <= g.Wo) {
                wk[size_t(taps)] = wt + Idx(ky * k + kx) * Co * C;
                dr[size_t(taps)] = dyb + (Idx(oy) * g.Wo + ox0) * Co;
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
          if (m0 + NP <= M && gather_taps(m0, NP, taps)) {
            dx_gather_block<VC, NP>(wk.data(), dr.data(), taps, Co, trow + Idx(m0) * tstride, tstride);
            m0 += NP;
          } else {
            gather_taps(m0, 1, taps);  // one pixel: every tap is wholly valid or not
            dx_gather_block<VC, 1>(wk.data(), dr.data(), taps, Co, trow + Idx(m0) * tstride, tstride);
            m0 += 1;
          }
        }
      }
  }
}

}  // namespace

bool conv_direct_supported(const ConvGeom& g, int pad) {
  return g_direct && pad == 0 && (g.Co == 8 || g.Co == 16 || g.Co == 32);
}

void conv_forward_direct(const ConvGeom& g, const float* x, const float* w, const float* bias, float* y, Idx b0,
                         Idx b1) {
  switch (g.Co) {
    case 8: return forward_v<1>(g, x, w, bias, y, b0, b1);
    case 16: return forward_v<2>(g, x, w, bias, y, b0, b1);
    default: return forward_v<4>(g, x, w, bias, y, b0, b1);
  }
}

void conv_backward_weights_direct(const ConvGeom& g, const float* x, const float* dy, float* dw, float* db, Idx b0,
                                  Idx b1) {
  switch (g.Co) {
    case 8: return backward_weights_v<1>(g, x, dy, dw, db, b0, b1);
    case 16: return backward_weights_v<2>(g, x, dy, dw, db, b0, b1);
    default: return backward_weights_v<4>(g, x, dy, dw, db, b0, b1);
  }
}

bool conv_direct_input_supported(const ConvGeom& g) {
  return conv_direct_supported(g, 0) && (g.C == 8 || g.C == 16 || g.C == 32);
}

void conv_backward_input_direct(const ConvGeom& g, const float* dy, const float* wt, float* dx, Idx b0, Idx b1) {
  switch (g.C) {
    case 8: return backward_input_v<1>(g, dy, wt, dx, b0, b1);
    case 16: return backward_input_v<2>(g, dy, wt, dx, b0, b1);
    default: return backward_input_v<4>(g, dy, wt, dx, b0, b1);
  }
}

#else  // no AVX2 + FMA: Conv2d keeps im2col + GEMM

bool conv_direct_supported(const ConvGeom&, int) { return false; }
bool conv_direct_input_supported(const ConvGeom&) { return false; }
// Unreachable: callers check conv_direct_supported first.
void conv_forward_direct(const ConvGeom&, const float*, const float*, const float*, float*, Idx, Idx) { std::abort(); }
void conv_backward_weights_direct(const ConvGeom&, const float*, const float*, float*, float*, Idx, Idx) {
  std::abort();
}
void conv_backward_input_direct(const ConvGeom&, const float*, const float*, float*, Idx, Idx) { std::abort(); }

#endif

void conv_transpose_weights(const ConvGeom& g, const float* w, float* wt) {
  for (int t = 0; t < g.k * g.k; ++t)
    for (int co = 0; co < g.Co; ++co)
      for (int c = 0; c < g.C; ++c) wt[(Idx(t) * g.Co + co) * g.C + c] = w[co + Idx(g.Co) * (Idx(t) * g.C + c)];
}

}  // namespace lane::nn::kernels
