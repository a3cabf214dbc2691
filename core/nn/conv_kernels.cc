#include "core/nn/conv_kernels.h"

#include "core/nn/conv_kernels_bf16.h"
#include "core/nn/kernel_blocks.h"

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
std::atomic<bool> g_direct{true}, g_bf16{false};
}

void set_direct_conv(bool on) { g_direct = on; }

bool set_bf16(bool on) {
  if (on && !bf16::available()) return false;
  g_bf16 = on;
  return true;
}

bool bf16_enabled() { return g_bf16; }

#ifdef LANE_CONV_DIRECT

namespace {

// The vector width: AVX2 (8 floats, 16 registers) and, in builds with AVX-512, 16 floats in 32
// registers. Each kernel is written once over S; S only changes how many channels one register
// holds and how many accumulators fit, not the order of any sum, so both widths give the same bits.
struct Ymm {
  using R = __m256;
  static constexpr int W = 8, kAcc = 12;  // lanes, accumulators that fit beside the operands
  static R load(const float* p) { return _mm256_loadu_ps(p); }
  static void store(float* p, R v) { _mm256_storeu_ps(p, v); }
  static R bcast(const float* p) { return _mm256_broadcast_ss(p); }
  static R fma(R a, R b, R c) { return _mm256_fmadd_ps(a, b, c); }
  static R add(R a, R b) { return _mm256_add_ps(a, b); }
  static R zero() { return _mm256_setzero_ps(); }
};
#ifdef __AVX512F__
struct Zmm {
  using R = __m512;
  static constexpr int W = 16, kAcc = 12;  // as AVX2 (24 of the 32 registers would also fit; not measured)
  static R load(const float* p) { return _mm512_loadu_ps(p); }
  static void store(float* p, R v) { _mm512_storeu_ps(p, v); }
  static R bcast(const float* p) { return _mm512_set1_ps(*p); }
  static R fma(R a, R b, R c) { return _mm512_fmadd_ps(a, b, c); }
  static R add(R a, R b) { return _mm512_add_ps(a, b); }
  static R zero() { return _mm512_setzero_ps(); }
};
#endif

// Pixels (or weight rows) per register block for V registers of channels: the accumulators fill
// S::kAcc registers, at most 12 pixels. Leftovers go in blocks of 3, then one at a time.
template <class S, int V>
constexpr int block_pixels() {
  return S::kAcc / V < 12 ? S::kAcc / V : 12;
}

// One register block: NP output pixels x S::W V output channels (Co: the weight's and the
// output's pixel stride), kernel rows [ky0, ky1). The accumulators start from y (ky0 > 0) or
// the bias.
template <class S, int V, int NP>
inline void forward_block(const float* x0, Idx row, Idx pstride, int kC, int ky0, int ky1, const float* w,
                          const typename S::R* bias, float* y) {
  constexpr int Co = S::W * V;
  typename S::R acc[NP][V];
  for (int p = 0; p < NP; ++p)
    for (int v = 0; v < V; ++v) acc[p][v] = ky0 == 0 ? bias[v] : S::load(y + p * Co + S::W * v);
  for (int ky = ky0; ky < ky1; ++ky) {
    const float* r = x0 + ky * row;
    const float* wk = w + Idx(ky) * kC * Co;
    for (int j = 0; j < kC; ++j) {
      typename S::R wv[V];
      for (int v = 0; v < V; ++v) wv[v] = S::load(wk + Idx(j) * Co + S::W * v);
      for (int p = 0; p < NP; ++p) {
        const typename S::R xs = S::bcast(r + p * pstride + j);
        for (int v = 0; v < V; ++v) acc[p][v] = S::fma(xs, wv[v], acc[p][v]);
      }
    }
  }
  for (int p = 0; p < NP; ++p)
    for (int v = 0; v < V; ++v) S::store(y + p * Co + S::W * v, acc[p][v]);
}

// All Co channels of a block of pixels; rows swept once per kernel row when the weight exceeds
// 16 KB (the 32-channel convs after the first: forward_ky_step).
template <class S, int V>
void forward_v(const ConvGeom& g, const float* x, const float* w, const float* bias, float* y, Idx b0, Idx b1) {
  constexpr int NP = block_pixels<S, V>();
  constexpr Idx Co = S::W * V;
  const Idx row = Idx(g.W) * g.C, pstride = Idx(g.stride) * g.C;
  const int kC = g.k * g.C;
  typename S::R bv[V];
  for (int v = 0; v < V; ++v) bv[v] = S::load(bias + S::W * v);
  for (Idx b = b0; b < b1; ++b) {
    const float* xb = x + b * g.in_size();
    float* yb = y + b * g.out_size();
    for_forward_blocks<NP>(g, forward_ky_step(g, sizeof(float)), [&](int oy, int ox, int ky0, int ky1, auto n) {
      forward_block<S, V, decltype(n)::value>(xb + (Idx(oy) * g.stride * g.W + Idx(ox) * g.stride) * g.C, row,
                                              pstride, kC, ky0, ky1, w, bv, yb + (Idx(oy) * g.Wo + ox) * Co);
    });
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
template <class S, int V, int KB>
inline void dw_block(const float* xb, const Idx* origin, const float* dy, int n, const Idx* off, float* dw) {
  constexpr int Co = S::W * V;
  typename S::R acc[KB][V];
  for (int r = 0; r < KB; ++r)
    for (int v = 0; v < V; ++v) acc[r][v] = S::load(dw + Idx(r) * Co + S::W * v);
  for (int p = 0; p < n; ++p) {
    typename S::R d[V];
    for (int v = 0; v < V; ++v) d[v] = S::load(dy + Idx(p) * Co + S::W * v);
    const float* xp = xb + origin[p];
    for (int r = 0; r < KB; ++r) {
      const typename S::R xs = S::bcast(xp + off[r]);
      for (int v = 0; v < V; ++v) acc[r][v] = S::fma(xs, d[v], acc[r][v]);
    }
  }
  for (int r = 0; r < KB; ++r)
    for (int v = 0; v < V; ++v) S::store(dw + Idx(r) * Co + S::W * v, acc[r][v]);
}

template <class S, int V>
void backward_weights_v(const ConvGeom& g, const float* x, const float* dy, float* dw, float* db, Idx b0, Idx b1) {
  constexpr int Co = S::W * V, KB = block_pixels<S, V>();
  constexpr int kTile = 128;  // output pixels per tile: their dy (16 KB at Co 32) and x lines stay in L1
  const std::vector<Idx> off = patch_offsets(g);
  const int K = int(off.size());
  const Idx P = Idx(g.Ho) * g.Wo;
  Idx origin[kTile];
  typename S::R bacc[V];
  for (int v = 0; v < V; ++v) bacc[v] = S::load(db + S::W * v);
  for (Idx b = b0; b < b1; ++b) {
    const float* xb = x + b * g.in_size();
    const float* dyb = dy + b * g.out_size();
    for (Idx p0 = 0; p0 < P; p0 += kTile) {
      const int n = int(std::min<Idx>(kTile, P - p0));
      for (int i = 0; i < n; ++i) {
        const Idx p = p0 + i, oy = p / g.Wo, ox = p % g.Wo;
        origin[i] = (oy * g.stride * g.W + ox * g.stride) * g.C;
        for (int v = 0; v < V; ++v) bacc[v] = S::add(bacc[v], S::load(dyb + (p0 + i) * Co + S::W * v));
      }
      const float* dyt = dyb + p0 * Co;
      for_blocks<KB>(K, [&](int kk, auto rows) {
        dw_block<S, V, decltype(rows)::value>(xb, origin, dyt, n, off.data() + kk, dw + Idx(kk) * Co);
      });
    }
  }
  for (int v = 0; v < V; ++v) S::store(db + S::W * v, bacc[v]);
}

// dx by gathering: each input pixel's C channels are summed in registers over every tap that
// reaches it, sum_{taps} wt[tap] (Co x C)^T dy(oy, ox), and stored once (no zero fill, no
// read-modify-write per tap). NP input pixels of one row with the same x parity (ix, ix + s, ...)
// see the same taps at NP consecutive output pixels, so their dy is read as one run.
template <class S, int VC, int NP>
inline void dx_gather_block(const float* const* wk, const float* const* dr, int taps, int Co, float* t, Idx tstride) {
  constexpr int C = S::W * VC;
  typename S::R acc[NP][VC];
  for (int p = 0; p < NP; ++p)
    for (int v = 0; v < VC; ++v) acc[p][v] = S::zero();
  for (int i = 0; i < taps; ++i) {
    const float* w = wk[i];
    const float* d = dr[i];
    for (int co = 0; co < Co; ++co) {
      typename S::R wv[VC];
      for (int v = 0; v < VC; ++v) wv[v] = S::load(w + Idx(co) * C + S::W * v);
      for (int p = 0; p < NP; ++p) {
        const typename S::R ds = S::bcast(d + p * Co + co);
        for (int v = 0; v < VC; ++v) acc[p][v] = S::fma(ds, wv[v], acc[p][v]);
      }
    }
  }
  for (int p = 0; p < NP; ++p)
    for (int v = 0; v < VC; ++v) S::store(t + p * tstride + S::W * v, acc[p][v]);
}

template <class S, int VC>
void backward_input_v(const ConvGeom& g, const float* dy, const float* wt, float* dx, Idx b0, Idx b1) {
  constexpr int C = S::W * VC, NP = block_pixels<S, VC>();
  const int Co = g.Co;
  const Idx tstride = Idx(g.stride) * C;  // between input pixels ix and ix + s
  std::vector<const float*> wk(size_t(g.k) * g.k), dr(size_t(g.k) * g.k);
  for (Idx b = b0; b < b1; ++b) {
    float* dxb = dx + b * g.in_size();
    const float* dyb = dy + b * g.out_size();
    for_dx_blocks<NP>(g, [&](auto n, int taps, const int* tap, const Idx* opix, Idx ipix) {
      for (int i = 0; i < taps; ++i) {
        wk[size_t(i)] = wt + Idx(tap[i]) * Co * C;
        dr[size_t(i)] = dyb + opix[i] * Co;
      }
      dx_gather_block<S, VC, decltype(n)::value>(wk.data(), dr.data(), taps, Co, dxb + ipix * C, tstride);
    });
  }
}

// Channels -> (vector type, registers): 8 always in one AVX2 register; 16 and 32 in AVX-512
// registers when the build has them.
template <template <class, int> class K, class... A>
void by_channels(int channels, A... a) {
#ifdef __AVX512F__
  switch (channels) {
    case 8: return K<Ymm, 1>::run(a...);
    case 16: return K<Zmm, 1>::run(a...);
    default: return K<Zmm, 2>::run(a...);
  }
#else
  switch (channels) {
    case 8: return K<Ymm, 1>::run(a...);
    case 16: return K<Ymm, 2>::run(a...);
    default: return K<Ymm, 4>::run(a...);
  }
#endif
}

template <class S, int V>
struct Forward {
  template <class... A>
  static void run(A... a) { forward_v<S, V>(a...); }
};
template <class S, int V>
struct BackwardWeights {
  template <class... A>
  static void run(A... a) { backward_weights_v<S, V>(a...); }
};
template <class S, int V>
struct BackwardInput {
  template <class... A>
  static void run(A... a) { backward_input_v<S, V>(a...); }
};

}  // namespace

bool conv_direct_supported(const ConvGeom& g, int pad) {
  return g_direct && pad == 0 && (g.Co == 8 || g.Co == 16 || g.Co == 32);
}

void conv_forward_direct(const ConvGeom& g, const float* x, const float* w, const float* bias, float* y, Idx b0,
                         Idx b1) {
  if (g_bf16 && bf16::forward(g, x, w, bias, y, b0, b1)) return;
  by_channels<Forward>(g.Co, g, x, w, bias, y, b0, b1);
}

void conv_backward_weights_direct(const ConvGeom& g, const float* x, const float* dy, float* dw, float* db, Idx b0,
                                  Idx b1) {
  if (g_bf16 && bf16::backward_weights(g, x, dy, dw, db, b0, b1)) return;
  by_channels<BackwardWeights>(g.Co, g, x, dy, dw, db, b0, b1);
}

bool conv_direct_input_supported(const ConvGeom& g) {
  return conv_direct_supported(g, 0) && (g.C == 8 || g.C == 16 || g.C == 32);
}

void conv_backward_input_direct(const ConvGeom& g, const float* dy, const float* wt, float* dx, Idx b0, Idx b1) {
  if (g_bf16 && bf16::backward_input(g, dy, wt, dx, b0, b1)) return;
  by_channels<BackwardInput>(g.C, g, dy, wt, dx, b0, b1);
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
