#include "core/nn/conv_kernels_bf16.h"

#include <cstring>
#include <vector>

#include "core/nn/kernel_blocks.h"

#if defined(__AVX512F__) && defined(__AVX512BF16__)
#include <immintrin.h>
#define LANE_BF16_KERNELS 1
#endif

namespace lane::nn::kernels::bf16 {

using Idx = std::ptrdiff_t;

#ifdef LANE_BF16_KERNELS

namespace {

// Per-thread scratch: the packed weight and one sample's operand in bfloat16.
std::vector<uint16_t>& scratch(int which) {
  thread_local std::vector<uint16_t> s[2];
  return s[which];
}

void to_bf16(const float* x, Idx n, uint16_t* out) {
  Idx i = 0;
  for (; i + 16 <= n; i += 16)
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + i), (__m256i)_mm512_cvtneps_pbh(_mm512_loadu_ps(x + i)));
  for (; i < n; ++i) out[i] = round(x[i]);
}

// Two consecutive bfloat16 values (p[0] in the low half) in every 32-bit lane.
inline __m512bh pair(const uint16_t* p) {
  int32_t v;
  std::memcpy(&v, p, 4);
  return (__m512bh)_mm512_set1_epi32(v);
}

inline __m512bh load(const uint16_t* p) { return (__m512bh)_mm512_loadu_si512(p); }

// Output pixels x 16 V channels over kernel rows [ky0, ky1): lane co of a weight vector holds the
// pair (w[2 j2][co], w[2 j2 + 1][co]) and the broadcast holds (x[2 j2], x[2 j2 + 1]). ld: the
// channels between one j2's weight pairs and the next's, and between one pixel's outputs and the
// next's (the conv's Co; a Linear layer's output size, its 16 V channels a slice of them).
template <int V, int NP>
inline void forward_block(const uint16_t* x0, Idx row, Idx pstride, int kC2, int ky0, int ky1, const uint16_t* wp,
                          const __m512* bias, float* y, Idx ld = 16 * V) {
  __m512 acc[NP][V];
  for (int p = 0; p < NP; ++p)
    for (int v = 0; v < V; ++v) acc[p][v] = ky0 == 0 ? bias[v] : _mm512_loadu_ps(y + p * ld + 16 * v);
  for (int ky = ky0; ky < ky1; ++ky) {
    const uint16_t* r = x0 + ky * row;
    const uint16_t* wk = wp + Idx(ky) * kC2 * ld * 2;
    for (int j2 = 0; j2 < kC2; ++j2) {
      __m512bh wv[V];
      for (int v = 0; v < V; ++v) wv[v] = load(wk + (Idx(j2) * ld + 16 * v) * 2);
      for (int p = 0; p < NP; ++p) {
        const __m512bh xs = pair(r + p * pstride + 2 * j2);
        for (int v = 0; v < V; ++v) acc[p][v] = _mm512_dpbf16_ps(acc[p][v], xs, wv[v]);
      }
    }
  }
  for (int p = 0; p < NP; ++p)
    for (int v = 0; v < V; ++v) _mm512_storeu_ps(y + p * ld + 16 * v, acc[p][v]);
}

template <int V>
void forward_v(const ConvGeom& g, const float* x, const float* w, const float* bias, float* y, Idx b0, Idx b1) {
  constexpr int NP = 12 / V;  // 12 accumulators, as the fp32 AVX-512 kernels
  constexpr Idx Co = 16 * V;
  const int kC = g.k * g.C, kC2 = kC / 2;
  const Idx row = Idx(g.W) * g.C, pstride = Idx(g.stride) * g.C;
  std::vector<uint16_t>& wp = scratch(0);  // [ky][j / 2][co][j % 2]
  wp.resize(size_t(g.k) * kC * Co);
  for (int ky = 0; ky < g.k; ++ky)
    for (int j = 0; j < kC; ++j)
      for (int co = 0; co < Co; ++co)
        wp[size_t(((Idx(ky) * kC2 + j / 2) * Co + co) * 2 + j % 2)] = round(w[co + Co * (Idx(ky) * kC + j)]);
  std::vector<uint16_t>& xs = scratch(1);
  xs.resize(size_t(g.in_size()));
  __m512 bv[V];
  for (int v = 0; v < V; ++v) bv[v] = _mm512_loadu_ps(bias + 16 * v);
  for (Idx b = b0; b < b1; ++b) {
    to_bf16(x + b * g.in_size(), g.in_size(), xs.data());
    float* yb = y + b * g.out_size();
    for_forward_blocks<NP>(g, forward_ky_step(g, 2), [&](int oy, int ox, int ky0, int ky1, auto n) {
      forward_block<V, decltype(n)::value>(xs.data() + (Idx(oy) * g.stride * g.W + Idx(ox) * g.stride) * g.C, row,
                                           pstride, kC2, ky0, ky1, wp.data(), bv, yb + (Idx(oy) * g.Wo + ox) * Co);
    });
  }
}

// NP input pixels x 16 VC channels, summed over the taps that reach them: lane c of a weight
// vector holds (wt[tap][2 co2][c], wt[tap][2 co2 + 1][c]), the broadcast (dy[2 co2], dy[2 co2 + 1]).
template <int VC, int NP>
inline void dx_block(const uint16_t* const* wk, const uint16_t* const* dr, int taps, int Co, float* t, Idx tstride) {
  constexpr int C = 16 * VC;
  __m512 acc[NP][VC];
  for (int p = 0; p < NP; ++p)
    for (int v = 0; v < VC; ++v) acc[p][v] = _mm512_setzero_ps();
  for (int i = 0; i < taps; ++i) {
    const uint16_t* w = wk[i];
    const uint16_t* d = dr[i];
    for (int co2 = 0; co2 < Co / 2; ++co2) {
      __m512bh wv[VC];
      for (int v = 0; v < VC; ++v) wv[v] = load(w + (Idx(co2) * C + 16 * v) * 2);
      for (int p = 0; p < NP; ++p) {
        const __m512bh ds = pair(d + p * Co + 2 * co2);
        for (int v = 0; v < VC; ++v) acc[p][v] = _mm512_dpbf16_ps(acc[p][v], ds, wv[v]);
      }
    }
  }
  for (int p = 0; p < NP; ++p)
    for (int v = 0; v < VC; ++v) _mm512_storeu_ps(t + p * tstride + 16 * v, acc[p][v]);
}

template <int VC>
void backward_input_v(const ConvGeom& g, const float* dy, const float* wt, float* dx, Idx b0, Idx b1) {
  constexpr int C = 16 * VC, NP = 12 / VC;
  const int Co = g.Co, taps_all = g.k * g.k;
  std::vector<uint16_t>& wp = scratch(0);  // [tap][co / 2][c][co % 2]
  wp.resize(size_t(taps_all) * Co * C);
  for (int t = 0; t < taps_all; ++t)
    for (int co = 0; co < Co; ++co)
      for (int c = 0; c < C; ++c)
        wp[size_t(((Idx(t) * (Co / 2) + co / 2) * C + c) * 2 + co % 2)] = round(wt[(Idx(t) * Co + co) * C + c]);
  std::vector<uint16_t>& ds = scratch(1);
  ds.resize(size_t(g.out_size()));
  const Idx tstride = Idx(g.stride) * C;
  std::vector<const uint16_t*> wk(static_cast<size_t>(taps_all)), dr(static_cast<size_t>(taps_all));
  for (Idx b = b0; b < b1; ++b) {
    to_bf16(dy + b * g.out_size(), g.out_size(), ds.data());
    float* dxb = dx + b * g.in_size();
    for_dx_blocks<NP>(g, [&](auto n, int taps, const int* tap, const Idx* opix, Idx ipix) {
      for (int i = 0; i < taps; ++i) {
        wk[size_t(i)] = wp.data() + Idx(tap[i]) * Co * C;
        dr[size_t(i)] = ds.data() + opix[i] * Co;
      }
      dx_block<VC, decltype(n)::value>(wk.data(), dr.data(), taps, Co, dxb + ipix * C, tstride);
    });
  }
}

// The permutation that turns [a[0..15] | b[0..15]] (16-bit elements) into (a[i], b[i]) pairs.
inline __m512i pair_index() {
  return _mm512_set_epi16(31, 15, 30, 14, 29, 13, 28, 12, 27, 11, 26, 10, 25, 9, 24, 8, 23, 7, 22, 6, 21, 5, 20, 4,
                          19, 3, 18, 2, 17, 1, 16, 0);
}

// n floats of two rows into n (a[i], b[i]) bfloat16 pairs (b null: zeros, the missing pixel of an
// odd tile): the operand layout vdpbf16ps sums in pairs. idx = pair_index().
inline void pack_pairs(const float* a, const float* b, int n, uint32_t* out, __m512i idx) {
  int j = 0;
  for (; j + 16 <= n; j += 16) {
    const __m512 va = _mm512_loadu_ps(a + j), vb = b ? _mm512_loadu_ps(b + j) : _mm512_setzero_ps();
    _mm512_storeu_si512(out + j, _mm512_permutexvar_epi16(idx, (__m512i)_mm512_cvtne2ps_pbh(vb, va)));
  }
  if (j < n) {
    const __mmask16 m = __mmask16((1u << (n - j)) - 1);
    const __m512 va = _mm512_maskz_loadu_ps(m, a + j), vb = b ? _mm512_maskz_loadu_ps(m, b + j) : _mm512_setzero_ps();
    _mm512_mask_storeu_epi32(out + j, m, _mm512_permutexvar_epi16(idx, (__m512i)_mm512_cvtne2ps_pbh(vb, va)));
  }
}

// dW rows [kk0, kk0 + KB) over a tile's pixel pairs: lane co of a dy vector holds the pair
// (dy[2 q][co], dy[2 q + 1][co]), the broadcast (x[2 q][kk], x[2 q + 1][kk]). ld: the channels
// of a dy pair row and of a dW row (the conv's Co; a Linear layer's output size).
template <int V, int KB>
inline void dw_block(const uint32_t* xp, Idx K, const uint32_t* dyp, int pairs, float* dw, Idx ld = 16 * V) {
  __m512 acc[KB][V];
  for (int r = 0; r < KB; ++r)
    for (int v = 0; v < V; ++v) acc[r][v] = _mm512_loadu_ps(dw + Idx(r) * ld + 16 * v);
  for (int q = 0; q < pairs; ++q) {
    __m512bh d[V];
    for (int v = 0; v < V; ++v) d[v] = (__m512bh)_mm512_loadu_si512(dyp + Idx(q) * ld + 16 * v);
    const uint32_t* xq = xp + Idx(q) * K;
    for (int r = 0; r < KB; ++r) {
      const __m512bh xs = (__m512bh)_mm512_set1_epi32(int32_t(xq[r]));
      for (int v = 0; v < V; ++v) acc[r][v] = _mm512_dpbf16_ps(acc[r][v], xs, d[v]);
    }
  }
  for (int r = 0; r < KB; ++r)
    for (int v = 0; v < V; ++v) _mm512_storeu_ps(dw + Idx(r) * ld + 16 * v, acc[r][v]);
}

template <int V>
void backward_weights_v(const ConvGeom& g, const float* x, const float* dy, float* dw, float* db, Idx b0, Idx b1) {
  constexpr int Co = 16 * V, KB = 12 / V;
  constexpr int kTile = 128;  // output pixels per tile, as the fp32 kernel: 64 pairs
  const int kC = g.k * g.C, K = g.k * kC;
  const Idx P = Idx(g.Ho) * g.Wo, row = Idx(g.W) * g.C;
  thread_local std::vector<uint32_t> xp, dyp;  // [pair][kk], [pair][co]: (even, odd pixel) bf16
  xp.resize(size_t(kTile / 2) * K);
  dyp.resize(size_t(kTile / 2) * Co);
  const __m512i idx = pair_index();
  __m512 bacc[V];
  for (int v = 0; v < V; ++v) bacc[v] = _mm512_loadu_ps(db + 16 * v);
  auto origin = [&](Idx p) { return (p / g.Wo * g.stride * g.W + p % g.Wo * g.stride) * g.C; };
  for (Idx b = b0; b < b1; ++b) {
    const float* xb = x + b * g.in_size();
    const float* dyb = dy + b * g.out_size();
    for (Idx p0 = 0; p0 < P; p0 += kTile) {
      const int n = int(std::min<Idx>(kTile, P - p0)), pairs = (n + 1) / 2;
      for (int i = 0; i < n; ++i)  // the bias gradient in fp32, in the fp32 kernel's order
        for (int v = 0; v < V; ++v) bacc[v] = _mm512_add_ps(bacc[v], _mm512_loadu_ps(dyb + (p0 + i) * Co + 16 * v));
      for (int q = 0; q < pairs; ++q) {
        const Idx pa = p0 + 2 * q, pb = pa + 1;
        const bool odd = 2 * q + 1 >= n;
        pack_pairs(dyb + pa * Co, odd ? nullptr : dyb + pb * Co, Co, dyp.data() + Idx(q) * Co, idx);
        const float* xa = xb + origin(pa);
        const float* xbp = odd ? nullptr : xb + origin(pb);
        for (int ky = 0; ky < g.k; ++ky)  // a kernel row of a patch is k * C consecutive floats
          pack_pairs(xa + ky * row, odd ? nullptr : xbp + ky * row, kC, xp.data() + Idx(q) * K + Idx(ky) * kC, idx);
      }
      for_blocks<KB>(K, [&](int kk, auto rows) {
        dw_block<V, decltype(rows)::value>(xp.data() + kk, K, dyp.data(), pairs, dw + Idx(kk) * Co);
      });
    }
  }
  for (int v = 0; v < V; ++v) _mm512_storeu_ps(db + 16 * v, bacc[v]);
}

constexpr int kLinearV = 2;  // a Linear layer's outputs in slices of 32 (two vectors)

}  // namespace

bool available() {
  static const bool cpu = __builtin_cpu_supports("avx512bf16");
  return cpu;
}

bool forward(const ConvGeom& g, const float* x, const float* w, const float* bias, float* y, Idx b0, Idx b1) {
  if ((g.k * g.C) % 2 != 0) return false;
  if (g.Co == 16) return forward_v<1>(g, x, w, bias, y, b0, b1), true;
  if (g.Co == 32) return forward_v<2>(g, x, w, bias, y, b0, b1), true;
  return false;
}

bool backward_weights(const ConvGeom& g, const float* x, const float* dy, float* dw, float* db, Idx b0, Idx b1) {
  if (g.Co == 16) return backward_weights_v<1>(g, x, dy, dw, db, b0, b1), true;
  if (g.Co == 32) return backward_weights_v<2>(g, x, dy, dw, db, b0, b1), true;
  return false;
}

bool backward_input(const ConvGeom& g, const float* dy, const float* wt, float* dx, Idx b0, Idx b1) {
  if (g.Co % 2 != 0) return false;
  if (g.C == 16) return backward_input_v<1>(g, dy, wt, dx, b0, b1), true;
  if (g.C == 32) return backward_input_v<2>(g, dy, wt, dx, b0, b1), true;
  return false;
}

bool linear_supported(Idx in, Idx out) { return available() && out % (16 * kLinearV) == 0 && in % 2 == 0; }

void linear_pack_weights(int in, int out, const float* w, uint32_t* wp) {
  const __m512i idx = pair_index();
  for (int j2 = 0; j2 < in / 2; ++j2)  // W's columns 2 j2 and 2 j2 + 1 are out consecutive floats each
    pack_pairs(w + Idx(2 * j2) * out, w + Idx(2 * j2 + 1) * out, out, wp + Idx(j2) * out, idx);
}

void linear_forward(int in, int out, const uint32_t* wp, const float* x, const float* bias, float* y, Idx b0,
                    Idx b1) {
  constexpr int NP = 12 / kLinearV, Co = 16 * kLinearV;
  std::vector<uint16_t>& xs = scratch(1);  // NP columns of x in bfloat16
  xs.resize(size_t(NP) * in);
  const uint16_t* w16 = reinterpret_cast<const uint16_t*>(wp);
  for_blocks<NP>(int(b1 - b0), [&](int i, auto n) {
    const Idx b = b0 + i;
    to_bf16(x + b * in, Idx(n) * in, xs.data());
    for (int co = 0; co < out; co += Co) {
      __m512 bv[kLinearV];
      for (int v = 0; v < kLinearV; ++v) bv[v] = _mm512_loadu_ps(bias + co + 16 * v);
      forward_block<kLinearV, decltype(n)::value>(xs.data(), 0, in, in / 2, 0, 1, w16 + Idx(co) * 2, bv,
                                                  y + b * out + co, out);
    }
  });
}

void linear_backward_weights(int in, int out, const float* x, const float* dy, float* dw, Idx b0, Idx b1) {
  constexpr int KB = 12 / kLinearV, Co = 16 * kLinearV;
  constexpr int kTile = 128;  // columns per tile: 64 pairs
  thread_local std::vector<uint32_t> xp, dyp;  // [pair][j], [pair][co]: (even, odd column) bf16
  xp.resize(size_t(kTile / 2) * in);
  dyp.resize(size_t(kTile / 2) * out);
  const __m512i idx = pair_index();
  for (Idx c0 = b0; c0 < b1; c0 += kTile) {
    const int n = int(std::min<Idx>(kTile, b1 - c0)), pairs = (n + 1) / 2;
    for (int q = 0; q < pairs; ++q) {
      const Idx a = c0 + 2 * q;
      const bool odd = 2 * q + 1 >= n;
      pack_pairs(dy + a * out, odd ? nullptr : dy + (a + 1) * out, out, dyp.data() + Idx(q) * out, idx);
      pack_pairs(x + a * in, odd ? nullptr : x + (a + 1) * in, in, xp.data() + Idx(q) * in, idx);
    }
    for (int co = 0; co < out; co += Co)
      for_blocks<KB>(in, [&](int j, auto rows) {
        dw_block<kLinearV, decltype(rows)::value>(xp.data() + j, in, dyp.data() + co, pairs, dw + Idx(j) * out + co,
                                                  out);
      });
  }
}

#else  // no AVX-512 BF16 in this build: the fp32 kernels run

bool available() { return false; }
bool forward(const ConvGeom&, const float*, const float*, const float*, float*, Idx, Idx) { return false; }
bool backward_input(const ConvGeom&, const float*, const float*, float*, Idx, Idx) { return false; }
bool backward_weights(const ConvGeom&, const float*, const float*, float*, float*, Idx, Idx) { return false; }
bool linear_supported(Idx, Idx) { return false; }
void linear_pack_weights(int, int, const float*, uint32_t*) {}
void linear_forward(int, int, const uint32_t*, const float*, const float*, float*, Idx, Idx) {}
void linear_backward_weights(int, int, const float*, const float*, float*, Idx, Idx) {}

#endif

}  // namespace lane::nn::kernels::bf16
