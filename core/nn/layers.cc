#include "core/nn/layers.h"

#include "core/nn/conv_kernels.h"
#include "core/nn/conv_kernels_bf16.h"
#include "core/nn/parallel.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <type_traits>

#ifdef __AVX512F__
#include <immintrin.h>
#endif

namespace lane::nn {

namespace {

template <class T>
void uniform_fill(Mat<T>& m, T bound, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-double(bound), double(bound));
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = T(u(rng));
}

// Smallest work (multiply-adds) worth a thread: below it the join costs more than it saves.
constexpr Eigen::Index kMinWork = 1 << 17;

void check_input(const char* what, Eigen::Index got, Eigen::Index want) {
  if (got != want)
    throw ShapeError(std::string(what) + ": input has " + std::to_string(got) + " features, expected " +
                     std::to_string(want));
}

kernels::ConvGeom conv_geom(ImageShape in, ImageShape out, int k, int stride) {
  return {in.height, in.width, in.channels, out.height, out.width, out.channels, k, stride};
}

// A Linear layer on n columns is a 1 x 1 convolution over one row of n "pixels" (x's columns are
// HWC pixels of `in` channels, W's layout is the conv weight's): the direct kernels then serve
// the narrow layers (8, 16 or 32 outputs) on many columns, e.g. the broadcast decoder's per-pixel
// MLP (32 x 32 on 65,536 columns), where Eigen's GEMM packs its whole input for a depth of 32.
kernels::ConvGeom linear_geom(Eigen::Index in, Eigen::Index out, Eigen::Index cols) {
  return {1, int(cols), int(in), 1, int(cols), int(out), 1, 1};
}

// Wide Linear layers (out a multiple of 32, in even) while the bf16 switch is on: the forward
// pass and the weight gradient in bfloat16 with fp32 sums (conv_kernels_bf16.h).
bool linear_bf16(Eigen::Index in, Eigen::Index out) {
  return kernels::bf16_enabled() && kernels::bf16::linear_supported(in, out);
}

}  // namespace

// ---------------------------------------------------------------- Linear
template <class T>
Linear<T>::Linear(Eigen::Index in, Eigen::Index out, const std::string& name)
    : w_(name + ".weight", out, in), b_(name + ".bias", out, 1) {}

template <class T>
void Linear<T>::init(std::mt19937& rng) {
  const T bound = T(1) / std::sqrt(T(w_.value.cols()));
  uniform_fill(w_.value, bound, rng);
  uniform_fill(b_.value, bound, rng);
}

template <class T>
void Linear<T>::forward(CMap<T> x, Mat<T>& y, Cache<T>& c) const {
  check_input("linear", x.rows(), in_size());
  y.resize(out_size(), x.cols());
  if constexpr (std::is_same_v<T, float>) {
    if (kernels::conv_direct_supported(linear_geom(in_size(), out_size(), x.cols()), 0)) {
      parallel_chunks(x.cols(), 1 + kMinWork / (in_size() * out_size()), [&](int, Eigen::Index b, Eigen::Index e) {
        kernels::conv_forward_direct(linear_geom(in_size(), out_size(), e - b), x.data() + b * in_size(),
                                     w_.value.data(), b_.value.data(), y.data() + b * out_size(), 0, 1);
      });
      return;
    }
    if (linear_bf16(in_size(), out_size())) {
      const int in = int(in_size()), out = int(out_size());
      c.m0.resize(Eigen::Index(in) * out / 2, 1);  // W's bfloat16 pairs, 4 bytes each as a float
      uint32_t* wp = reinterpret_cast<uint32_t*>(c.m0.data());
      kernels::bf16::linear_pack_weights(in, out, w_.value.data(), wp);
      parallel_chunks(x.cols(), 1 + kMinWork / (in_size() * out_size()), [&](int, Eigen::Index b, Eigen::Index e) {
        kernels::bf16::linear_forward(in, out, wp, x.data(), b_.value.data(), y.data(), b, e);
      });
      return;
    }
  }
  // Wide layers: each thread takes a slice of W's rows (packs half of W, not all of it); narrow
  // ones (the Q head, batch 1 stays serial): a slice of the batch.
  if (out_size() >= 64) {
    parallel_chunks(out_size(), 1 + kMinWork / (in_size() * x.cols()), [&](int, Eigen::Index b, Eigen::Index e) {
      auto yb = y.middleRows(b, e - b);
      yb.noalias() = w_.value.middleRows(b, e - b) * x;
      yb.colwise() += b_.value.col(0).segment(b, e - b);
    });
  } else {
    parallel_chunks(x.cols(), 1 + kMinWork / (in_size() * out_size()), [&](int, Eigen::Index b, Eigen::Index e) {
      auto yb = y.middleCols(b, e - b);
      yb.noalias() = w_.value * x.middleCols(b, e - b);
      yb.colwise() += b_.value.col(0);
    });
  }
}

// dL/dW in bfloat16 (linear_bf16), per chunk of columns; false (nothing done) when the layer
// has no bf16 kernel or the switch is off.
template <class T>
bool Linear<T>::backward_weights_bf16(CMap<T> x, const Mat<T>& dy, Cache<T>& c) {
  if constexpr (std::is_same_v<T, float>) {
    if (!linear_bf16(in_size(), out_size())) return false;
    const int in = int(in_size()), out = int(out_size());
    const Eigen::Index min_chunk = 1 + kMinWork / (in_size() * dy.cols());
    const int nc = chunk_count(dy.cols(), min_chunk);
    c.parts.resize(size_t(nc));
    if (nc > 1)
      for (auto& p : c.parts) p.setZero(out, in);
    parallel_chunks(dy.cols(), min_chunk, [&](int t, Eigen::Index b, Eigen::Index e) {
      float* dw = nc > 1 ? c.parts[size_t(t)].data() : w_.grad.data();
      kernels::bf16::linear_backward_weights(in, out, x.data(), dy.data(), dw, b, e);
    });
    if (nc > 1)
      for (const auto& p : c.parts) w_.grad += p;
    return true;
  }
  return false;
}

template <class T>
void Linear<T>::backward(CMap<T> x, const Mat<T>&, const Mat<T>& dy, Mat<T>* dx, Cache<T>& c) {
  if constexpr (std::is_same_v<T, float>) {
    const kernels::ConvGeom g = linear_geom(in_size(), out_size(), dy.cols());
    if (kernels::conv_direct_supported(g, 0) && (!dx || kernels::conv_direct_input_supported(g))) {
      // per thread: partial dW, db over its columns (the 1 x 1 conv's weight gradient), its dx columns
      const int nt = nn_threads();
      c.parts.resize(2 * size_t(nt));
      for (int i = 0; i < nt; ++i) {
        c.parts[size_t(i)].setZero(out_size(), in_size());
        c.parts[size_t(nt + i)].setZero(out_size(), 1);
      }
      if (dx) {
        dx->resize(in_size(), dy.cols());
        c.m0.resize(in_size() * out_size(), 1);
        kernels::conv_transpose_weights(g, w_.value.data(), c.m0.data());
      }
      parallel_chunks(dy.cols(), 1 + kMinWork / (in_size() * out_size()), [&](int t, Eigen::Index b, Eigen::Index e) {
        const kernels::ConvGeom gt = linear_geom(in_size(), out_size(), e - b);
        kernels::conv_backward_weights_direct(gt, x.data() + b * in_size(), dy.data() + b * out_size(),
                                              c.parts[size_t(t)].data(), c.parts[size_t(nt + t)].data(), 0, 1);
        if (dx)
          kernels::conv_backward_input_direct(gt, dy.data() + b * out_size(), c.m0.data(), dx->data() + b * in_size(),
                                              0, 1);
      });
      for (int i = 0; i < nt; ++i) {
        w_.grad += c.parts[size_t(i)];
        b_.grad += c.parts[size_t(nt + i)];
      }
      return;
    }
  }
  const Eigen::Index work = in_size() * dy.cols();
  if (!backward_weights_bf16(x, dy, c)) {
    // dL/dW = dy x^T, cut along the longer side of W (columns when equal: contiguous slices)
    if (out_size() > in_size()) {
      parallel_chunks(out_size(), 1 + kMinWork / work, [&](int, Eigen::Index b, Eigen::Index e) {
        w_.grad.middleRows(b, e - b).noalias() += dy.middleRows(b, e - b) * x.transpose();
      });
    } else {
      parallel_chunks(in_size(), 1 + kMinWork / (out_size() * dy.cols()), [&](int, Eigen::Index b, Eigen::Index e) {
        w_.grad.middleCols(b, e - b).noalias() += dy * x.middleRows(b, e - b).transpose();
      });
    }
  }
  b_.grad.col(0) += dy.rowwise().sum();
  if (dx) {
    dx->resize(in_size(), dy.cols());
    // dL/dx = W^T dy, cut along dx's rows (W's columns) for wide inputs, else along the batch
    if (in_size() >= 64) {
      parallel_chunks(in_size(), 1 + kMinWork / (out_size() * dy.cols()), [&](int, Eigen::Index b, Eigen::Index e) {
        dx->middleRows(b, e - b).noalias() = w_.value.middleCols(b, e - b).transpose() * dy;
      });
    } else {
      parallel_chunks(dy.cols(), 1 + kMinWork / (in_size() * out_size()), [&](int, Eigen::Index b, Eigen::Index e) {
        dx->middleCols(b, e - b).noalias() = w_.value.transpose() * dy.middleCols(b, e - b);
      });
    }
  }
}

// ---------------------------------------------------------------- Conv2d
template <class T>
Conv2d<T>::Conv2d(ImageShape in, int out_channels, int kernel, int stride, Padding padding,
                  const std::string& name)
    : in_(in),
      k_(kernel),
      stride_(stride),
      pad_(padding == Padding::kSame ? (kernel - 1) / 2 : 0),
      w_(name + ".weight", out_channels, Eigen::Index(kernel) * kernel * in.channels),
      b_(name + ".bias", out_channels, 1) {
  if (kernel < 1 || stride < 1 || in.channels < 1) throw ShapeError("conv2d: bad kernel/stride/channels");
  if (padding == Padding::kSame && kernel % 2 == 0) throw ShapeError("conv2d: same padding needs an odd kernel");
  out_.height = (in.height + 2 * pad_ - kernel) / stride + 1;
  out_.width = (in.width + 2 * pad_ - kernel) / stride + 1;
  out_.channels = out_channels;
  if (in.height + 2 * pad_ < kernel || in.width + 2 * pad_ < kernel || out_.height < 1 || out_.width < 1)
    throw ShapeError("conv2d: input " + std::to_string(in.height) + "x" + std::to_string(in.width) +
                     " smaller than kernel " + std::to_string(kernel));
}

template <class T>
void Conv2d<T>::init(std::mt19937& rng) {
  const T bound = T(1) / std::sqrt(T(w_.value.cols()));
  uniform_fill(w_.value, bound, rng);
  uniform_fill(b_.value, bound, rng);
}

// col(:, b*P + oy*Wo + ox) = the k x k x C patch under output pixel (oy, ox) of sample b, zero
// where it hangs over the padding. One patch row (fixed ky) is k*C contiguous input values.
template <class T>
void Conv2d<T>::im2col(CMap<T> x, Mat<T>& col, Eigen::Index b0, Eigen::Index b1) const {
  const int C = in_.channels, H = in_.height, W = in_.width, Ho = out_.height, Wo = out_.width;
  const Eigen::Index K = w_.value.cols(), P = Eigen::Index(Ho) * Wo;
  const Eigen::Index in_sz = in_.size();
  for (Eigen::Index b = b0; b < b1; ++b) {
    const T* xb = x.data() + b * in_sz;
    for (int oy = 0; oy < Ho; ++oy) {
      for (int ox = 0; ox < Wo; ++ox) {
        T* dst = col.data() + ((b - b0) * P + Eigen::Index(oy) * Wo + ox) * K;
        const int iy0 = oy * stride_ - pad_, ix0 = ox * stride_ - pad_;
        const bool inside = iy0 >= 0 && ix0 >= 0 && iy0 + k_ <= H && ix0 + k_ <= W;
        for (int ky = 0; ky < k_; ++ky) {
          const int iy = iy0 + ky;
          T* d = dst + Eigen::Index(ky) * k_ * C;
          if (inside) {
            std::memcpy(d, xb + (Eigen::Index(iy) * W + ix0) * C, sizeof(T) * k_ * C);
            continue;
          }
          for (int kx = 0; kx < k_; ++kx) {
            const int ix = ix0 + kx;
            if (iy < 0 || iy >= H || ix < 0 || ix >= W)
              std::memset(d + kx * C, 0, sizeof(T) * C);
            else
              std::memcpy(d + kx * C, xb + (Eigen::Index(iy) * W + ix) * C, sizeof(T) * C);
          }
        }
      }
    }
  }
}

template <class T>
void Conv2d<T>::col2im(const Mat<T>& col, Mat<T>& dx, Eigen::Index b0, Eigen::Index b1) const {
  const int C = in_.channels, H = in_.height, W = in_.width, Ho = out_.height, Wo = out_.width;
  const Eigen::Index K = w_.value.cols(), P = Eigen::Index(Ho) * Wo;
  const Eigen::Index in_sz = in_.size();
  for (Eigen::Index b = b0; b < b1; ++b) {
    T* xb = dx.data() + b * in_sz;
    std::memset(xb, 0, sizeof(T) * in_sz);
    for (int oy = 0; oy < Ho; ++oy) {
      for (int ox = 0; ox < Wo; ++ox) {
        const T* src = col.data() + ((b - b0) * P + Eigen::Index(oy) * Wo + ox) * K;
        const int iy0 = oy * stride_ - pad_, ix0 = ox * stride_ - pad_;
        for (int ky = 0; ky < k_; ++ky) {
          const int iy = iy0 + ky;
          if (iy < 0 || iy >= H) continue;
          for (int kx = 0; kx < k_; ++kx) {
            const int ix = ix0 + kx;
            if (ix < 0 || ix >= W) continue;
            const T* s = src + (Eigen::Index(ky) * k_ + kx) * C;
            T* d = xb + (Eigen::Index(iy) * W + ix) * C;
            for (int c = 0; c < C; ++c) d[c] += s[c];
          }
        }
      }
    }
  }
}

// Samples per im2col block: its patches (K x s*P floats) stay in L2 for the GEMM that reads them.
template <class T>
Eigen::Index conv_block(Eigen::Index K, Eigen::Index P) {
  return std::max<Eigen::Index>(1, (Eigen::Index(1) << 16) / (K * P));
}

// Patches are never stored for the whole batch: each thread builds them per small block into its
// own scratch (forward and again in backward), which costs less memory traffic than writing and
// re-reading a batch-sized im2col buffer (about 2x the input).
template <class T>
Eigen::Index Conv2d<T>::min_chunk() const {
  return 1 + kMinWork / (Eigen::Index(out_.height) * out_.width * w_.value.cols() * out_.channels);
}

template <class T>
void Conv2d<T>::forward(CMap<T> x, Mat<T>& y, Cache<T>& c) const {
  check_input("conv2d", x.rows(), in_size());
  const Eigen::Index B = x.cols(), P = Eigen::Index(out_.height) * out_.width, K = w_.value.cols();
  if constexpr (std::is_same_v<T, float>) {
    const kernels::ConvGeom g = conv_geom(in_, out_, k_, stride_);
    if (kernels::conv_direct_supported(g, pad_)) {
      y.resize(out_size(), B);
      parallel_chunks(B, min_chunk(), [&](int, Eigen::Index b, Eigen::Index e) {
        kernels::conv_forward_direct(g, x.data(), w_.value.data(), b_.value.data(), y.data(), b, e);
      });
      return;
    }
  }
  const Eigen::Index sb = conv_block<T>(K, P);
  const int nt = nn_threads();
  c.parts.resize(4 * size_t(nt));
  y.resize(out_size(), B);
  MMap<T> yv(y.data(), out_.channels, B * P);  // HWC output: channels fastest
  parallel_chunks(B, min_chunk(), [&](int t, Eigen::Index b, Eigen::Index e) {
    Mat<T>& col = c.parts[t];
    col.resize(K, sb * P);
    for (Eigen::Index s0 = b; s0 < e; s0 += sb) {
      const Eigen::Index s1 = std::min(e, s0 + sb), n = (s1 - s0) * P;
      im2col(x, col, s0, s1);
      auto yb = yv.middleCols(s0 * P, n);
      yb.noalias() = w_.value * col.leftCols(n);
      yb.colwise() += b_.value.col(0);
    }
  });
}

template <class T>
void Conv2d<T>::backward(CMap<T> x, const Mat<T>&, const Mat<T>& dy, Mat<T>* dx, Cache<T>& c) {
  const Eigen::Index B = dy.cols(), P = Eigen::Index(out_.height) * out_.width;
  CMap<T> dyv(dy.data(), out_.channels, B * P);
  const Eigen::Index K = w_.value.cols(), Co = out_.channels;
  const Eigen::Index sb = conv_block<T>(K, P);
  const int nt = nn_threads();
  c.parts.resize(4 * size_t(nt));
  for (int i = 0; i < nt; ++i) {
    c.parts[nt + i].setZero(Co, K);
    c.parts[2 * nt + i].setZero(Co, 1);
  }
  if (dx) dx->resize(in_size(), B);
  if constexpr (std::is_same_v<T, float>) {
    const kernels::ConvGeom g = conv_geom(in_, out_, k_, stride_);
    if (kernels::conv_direct_supported(g, pad_) && (!dx || kernels::conv_direct_input_supported(g))) {
      if (dx) {
        c.m0.resize(K * Co, 1);
        kernels::conv_transpose_weights(g, w_.value.data(), c.m0.data());
      }
      parallel_chunks(B, min_chunk(), [&](int t, Eigen::Index b, Eigen::Index e) {
        kernels::conv_backward_weights_direct(g, x.data(), dy.data(), c.parts[nt + t].data(), c.parts[2 * nt + t].data(),
                                              b, e);
        if (dx) kernels::conv_backward_input_direct(g, dy.data(), c.m0.data(), dx->data(), b, e);
      });
      for (int i = 0; i < nt; ++i) {
        w_.grad += c.parts[nt + i];
        b_.grad += c.parts[2 * nt + i];
      }
      return;
    }
  }
  // per thread: partial dW = dy col^T and db over its samples; dcol = W^T dy and col2im for them
  parallel_chunks(B, min_chunk(), [&](int t, Eigen::Index b, Eigen::Index e) {
    Mat<T>& col = c.parts[t];
    Mat<T>& dcol = c.parts[3 * nt + t];
    col.resize(K, sb * P);
    if (dx) dcol.resize(K, sb * P);
    for (Eigen::Index s0 = b; s0 < e; s0 += sb) {
      const Eigen::Index s1 = std::min(e, s0 + sb), n = (s1 - s0) * P;
      const auto dyb = dyv.middleCols(s0 * P, n);
      im2col(x, col, s0, s1);
      c.parts[nt + t].noalias() += dyb * col.leftCols(n).transpose();
      c.parts[2 * nt + t] += dyb.rowwise().sum();
      if (dx) {
        dcol.leftCols(n).noalias() = w_.value.transpose() * dyb;
        col2im(dcol, *dx, s0, s1);
      }
    }
  });
  for (int i = 0; i < nt; ++i) {
    w_.grad += c.parts[nt + i];
    b_.grad += c.parts[2 * nt + i];
  }
}

// ---------------------------------------------------------------- LayerNorm
template <class T>
LayerNorm<T>::LayerNorm(Eigen::Index size, Eigen::Index channels, T eps, const std::string& name, bool relu)
    : size_(size), channels_(channels), eps_(eps), relu_(relu), gamma_(name + ".gamma", channels, 1), beta_(name + ".beta", channels, 1) {
  if (channels < 1 || size % channels != 0) throw ShapeError("layernorm: size must be a multiple of channels");
  gamma_.value.setOnes();
}

template <class T>
void LayerNorm<T>::init(std::mt19937&) {
  gamma_.value.setOnes();
  beta_.value.setZero();
}

namespace {

// x / C for the LayerNorm's means: x * (1 / C) when C is a power of two, which is the same
// number (scaling by a power of two is exact, so both round the same quotient) without a
// division on each pixel's dependency chain.
template <class T>
struct DivideByChannels {
  explicit DivideByChannels(Eigen::Index c) : c(T(c)), inv(T(1) / T(c)), pow2((c & (c - 1)) == 0) {}
  T operator()(T x) const { return pow2 ? x * inv : x / c; }
  T c, inv;
  bool pow2;
};

#ifdef __AVX512F__
// Which column's packet goes in which slot of butterfly_sums (a 4 x 4 transpose: its own inverse).
constexpr int kButterflySlot[16] = {0, 4, 8, 12, 1, 5, 9, 13, 2, 6, 10, 14, 3, 7, 11, 15};

// Lane p of the result: the sum of the 16 lanes of v[slot of p], added in the order Eigen's
// predux adds one packet's lanes (lanes i and i + 8, then i + 4, i + 2, i + 1), so each sum has
// the bits of the column-by-column code; but the 16 columns' reductions share every shuffle and
// add (15 x 3 instructions instead of 16 x 8 in dependent chains).
inline __m512 butterfly_sums(__m512* v) {
  constexpr int kLo = 0x44, kHi = 0xee;  // f32x4 lanes (0, 1 | 0, 1), (2, 3 | 2, 3)
  constexpr int kEven = 0x88, kOdd = 0xdd;  // (0, 2 | 0, 2), (1, 3 | 1, 3)
  for (int k = 0; k < 8; ++k)  // lanes i + (i + 8) of two columns in one vector
    v[k] = _mm512_add_ps(_mm512_shuffle_f32x4(v[2 * k], v[2 * k + 1], kLo),
                         _mm512_shuffle_f32x4(v[2 * k], v[2 * k + 1], kHi));
  for (int k = 0; k < 4; ++k)  // + (i + 4): four columns
    v[k] = _mm512_add_ps(_mm512_shuffle_f32x4(v[2 * k], v[2 * k + 1], kEven),
                         _mm512_shuffle_f32x4(v[2 * k], v[2 * k + 1], kOdd));
  for (int k = 0; k < 2; ++k)  // + (i + 2): eight
    v[k] = _mm512_add_ps(_mm512_shuffle_ps(v[2 * k], v[2 * k + 1], kLo), _mm512_shuffle_ps(v[2 * k], v[2 * k + 1], kHi));
  return _mm512_add_ps(_mm512_shuffle_ps(v[0], v[1], kEven), _mm512_shuffle_ps(v[0], v[1], kOdd));  // + (i + 1)
}

// 16 columns of 32 channels: mu[p] = (their sum) / 32 and ss[p] = (sum of squared deviations) / 32,
// each operation as the column-by-column code compiles (the first add x[i] + x[i + 16]; the
// squares fma(h[i + 16], h[i + 16], h[i]^2); scaling by 1/32 exact), so the same bits.
inline void layernorm_moments_16x32(const float* x, float* mu, float* ss) {
  __m512 v[16];
  for (int k = 0; k < 16; ++k) {
    const float* xc = x + kButterflySlot[k] * 32;
    v[k] = _mm512_add_ps(_mm512_loadu_ps(xc), _mm512_loadu_ps(xc + 16));
  }
  const __m512 inv = _mm512_set1_ps(1.f / 32);
  _mm512_storeu_ps(mu, _mm512_mul_ps(butterfly_sums(v), inv));
  for (int k = 0; k < 16; ++k) {
    const int p = kButterflySlot[k];
    const __m512 m = _mm512_set1_ps(mu[p]);
    const __m512 h0 = _mm512_sub_ps(_mm512_loadu_ps(x + p * 32), m), h1 = _mm512_sub_ps(_mm512_loadu_ps(x + p * 32 + 16), m);
    v[k] = _mm512_fmadd_ps(h1, h1, _mm512_mul_ps(h0, h0));
  }
  _mm512_storeu_ps(ss, _mm512_mul_ps(butterfly_sums(v), inv));
}

// layernorm_backward_cols for 16 columns of 32 channels, with each operation as the column-by-column
// code compiles it (dgamma += fma(dy, xhat, dgamma) column after column; the means of dxhat and
// dxhat * xhat by butterfly_sums; dx = rstd * fnmadd(xhat, m2, dxhat - m1)): the same bits.
template <bool RELU>
void layernorm_backward_16x32(const float* dy, const float* x, const float* y, const float* mu, const float* rstd,
                              const float* gamma, float* dx, float* dg, float* db) {
  const __m512 g0 = _mm512_loadu_ps(gamma), g1 = _mm512_loadu_ps(gamma + 16);
  __m512 dg0 = _mm512_loadu_ps(dg), dg1 = _mm512_loadu_ps(dg + 16), db0 = _mm512_loadu_ps(db),
         db1 = _mm512_loadu_ps(db + 16);
  __m512 h[16][2], dxh[16][2], s1[16], s2[16];  // by column; the packets to sum by slot
  const __m512 zero = _mm512_setzero_ps();
  for (int p = 0; p < 16; ++p) {
    const float* dyp = dy + p * 32;
    __m512 d0, d1;
    if constexpr (RELU) {
      d0 = _mm512_maskz_loadu_ps(_mm512_cmp_ps_mask(_mm512_loadu_ps(y + p * 32), zero, _CMP_GT_OQ), dyp);
      d1 = _mm512_maskz_loadu_ps(_mm512_cmp_ps_mask(_mm512_loadu_ps(y + p * 32 + 16), zero, _CMP_GT_OQ), dyp + 16);
    } else {
      d0 = _mm512_loadu_ps(dyp);
      d1 = _mm512_loadu_ps(dyp + 16);
    }
    const __m512 m = _mm512_set1_ps(mu[p]), r = _mm512_set1_ps(rstd[p]);
    h[p][0] = _mm512_mul_ps(_mm512_sub_ps(_mm512_loadu_ps(x + p * 32), m), r);
    h[p][1] = _mm512_mul_ps(_mm512_sub_ps(_mm512_loadu_ps(x + p * 32 + 16), m), r);
    dg0 = _mm512_fmadd_ps(d0, h[p][0], dg0);
    dg1 = _mm512_fmadd_ps(d1, h[p][1], dg1);
    db0 = _mm512_add_ps(db0, d0);
    db1 = _mm512_add_ps(db1, d1);
    dxh[p][0] = _mm512_mul_ps(d0, g0);
    dxh[p][1] = _mm512_mul_ps(d1, g1);
  }
  _mm512_storeu_ps(dg, dg0);
  _mm512_storeu_ps(dg + 16, dg1);
  _mm512_storeu_ps(db, db0);
  _mm512_storeu_ps(db + 16, db1);
  if (!dx) return;
  for (int k = 0; k < 16; ++k) {
    const int p = kButterflySlot[k];
    s1[k] = _mm512_add_ps(dxh[p][0], dxh[p][1]);
    s2[k] = _mm512_fmadd_ps(h[p][1], dxh[p][1], _mm512_mul_ps(h[p][0], dxh[p][0]));
  }
  const __m512 inv = _mm512_set1_ps(1.f / 32);
  alignas(64) float m1[16], m2[16];
  _mm512_store_ps(m1, _mm512_mul_ps(butterfly_sums(s1), inv));
  _mm512_store_ps(m2, _mm512_mul_ps(butterfly_sums(s2), inv));
  for (int p = 0; p < 16; ++p) {
    const __m512 a = _mm512_set1_ps(m1[p]), b = _mm512_set1_ps(m2[p]), r = _mm512_set1_ps(rstd[p]);
    for (int v = 0; v < 2; ++v)
      _mm512_storeu_ps(dx + p * 32 + 16 * v,
                       _mm512_mul_ps(_mm512_fnmadd_ps(h[p][v], b, _mm512_sub_ps(dxh[p][v], a)), r));
  }
}
#endif

// n columns of a (C, N) LayerNorm (every pointer at the first of them). CC is C when it is a
// compile-time constant (the conv encoders' 32 channels: Eigen then unrolls and vectorizes each
// column), else Eigen::Dynamic. Blocks of 16 columns: their means and squared deviations first,
// then the 16 square roots and reciprocals as vector instructions (correctly rounded, as the
// scalar ones: the same bits), then the outputs; a column at a time, the division and square
// root chain of each column stalled the loop.
template <class T, int CC, bool RELU>
void layernorm_forward_cols(const T* x, T* mu, T* rstd, T* y, const T* gamma, const T* beta, Eigen::Index C, T eps,
                            Eigen::Index n) {
  using Vec = Eigen::Matrix<T, CC, 1>;
  using Block = Eigen::Array<T, 16, 1>;
  const Eigen::Map<const Vec> g(gamma, C), bt(beta, C);
  const DivideByChannels<T> per_channel(C);
  Vec hj(C);
  Block ss = Block::Zero(), r;
  for (Eigen::Index j0 = 0; j0 < n; j0 += 16) {
    const Eigen::Index m = std::min<Eigen::Index>(16, n - j0);
    bool done = false;
#ifdef __AVX512F__
    if constexpr (CC == 32 && std::is_same_v<T, float>)
      if (m == 16) {
        layernorm_moments_16x32(x + j0 * C, mu + j0, ss.data());
        done = true;
      }
#endif
    for (Eigen::Index i = 0; i < m && !done; ++i) {
      const Eigen::Map<const Vec> xj(x + (j0 + i) * C, C);
      const T mean = per_channel(xj.sum());
      mu[j0 + i] = mean;
      hj = xj.array() - mean;
      ss[i] = per_channel(hj.squaredNorm());
    }
    r = T(1) / (ss + eps).sqrt();
    for (Eigen::Index i = 0; i < m; ++i) {
      const Eigen::Index j = j0 + i;
      const Eigen::Map<const Vec> xj(x + j * C, C);
      Eigen::Map<Vec> yj(y + j * C, C);
      rstd[j] = r[i];
      hj = xj.array() - mu[j];
      hj *= r[i];
      if constexpr (RELU)
        yj = (hj.cwiseProduct(g) + bt).cwiseMax(T(0));
      else
        yj = hj.cwiseProduct(g) + bt;
    }
  }
}

// dx = rstd * (dxhat - mean(dxhat) - xhat * mean(dxhat * xhat)), dxhat = gamma * dy; adds the
// columns' dL/dgamma and dL/dbeta into dg, dbeta (the caller's per-thread partial sums). xhat is
// recomputed from x with the forward pass's operations, (x - mean) * rstd, so it has the forward
// pass's bits without a stored copy. RELU: dy first passes the ReLU's gradient (zero where the
// output y is 0).
template <class T, int CC, bool RELU>
void layernorm_backward_cols(const T* dy_in, const T* x, const T* y, const T* mu, const T* rstd, const T* gamma,
                             T* dx, T* dg, T* dbeta, Eigen::Index C, Eigen::Index n) {
  using Vec = Eigen::Matrix<T, CC, 1>;
  const Eigen::Map<const Vec> g(gamma, C);
  Eigen::Map<Vec> dgv(dg, C), dbv(dbeta, C);
  const DivideByChannels<T> per_channel(C);
  Vec dxh(C), dyr(C), hj(C);
  Eigen::Index j = 0;
#ifdef __AVX512F__
  if constexpr (CC == 32 && std::is_same_v<T, float>)
    for (; j + 16 <= n; j += 16)
      layernorm_backward_16x32<RELU>(dy_in + j * C, x + j * C, y + j * C, mu + j, rstd + j, gamma,
                                     dx ? dx + j * C : nullptr, dg, dbeta);
#endif
  for (; j < n; ++j) {
    if constexpr (RELU)
      dyr = (Eigen::Map<const Vec>(y + j * C, C).array() > T(0)).select(Eigen::Map<const Vec>(dy_in + j * C, C), T(0));
    else
      dyr = Eigen::Map<const Vec>(dy_in + j * C, C);
    const auto& dyj = dyr;
    hj = Eigen::Map<const Vec>(x + j * C, C).array() - mu[j];
    hj *= rstd[j];
    dgv += dyj.cwiseProduct(hj);
    dbv += dyj;
    if (!dx) continue;
    dxh = dyj.cwiseProduct(g);
    const T m1 = per_channel(dxh.sum()), m2 = per_channel(dxh.dot(hj));
    Eigen::Map<Vec>(dx + j * C, C) = rstd[j] * (dxh.array() - m1 - hj.array() * m2).matrix();
  }
}

// Calls f(channels, relu) with compile-time constants: channels 32 (the encoders') or
// Eigen::Dynamic, relu true or false.
template <class F>
void with_layernorm_kind(Eigen::Index C, bool relu, F&& f) {
  using Fixed = std::integral_constant<int, 32>;
  using Dyn = std::integral_constant<int, Eigen::Dynamic>;
  if (C == 32)
    relu ? f(Fixed{}, std::true_type{}) : f(Fixed{}, std::false_type{});
  else
    relu ? f(Dyn{}, std::true_type{}) : f(Dyn{}, std::false_type{});
}

}  // namespace

template <class T>
void LayerNorm<T>::prepare(CMap<T> x, Mat<T>& y, Cache<T>& c) const {
  check_input("layernorm", x.rows(), size_);
  const Eigen::Index N = x.size() / channels_;
  c.m0.resize(1, N);  // mean of each group
  c.m1.resize(1, N);  // 1/sqrt(var + eps)
  y.resize(x.rows(), x.cols());
}

template <class T>
void LayerNorm<T>::forward_groups(const T* x, T* y, Cache<T>& c, Eigen::Index j0, Eigen::Index j1) const {
  with_layernorm_kind(channels_, relu_, [&](auto cc, auto relu) {
    layernorm_forward_cols<T, decltype(cc)::value, decltype(relu)::value>(
        x, c.m0.data() + j0, c.m1.data() + j0, y, gamma_.value.data(), beta_.value.data(), channels_, eps_, j1 - j0);
  });
}

template <class T>
Eigen::Index LayerNorm<T>::min_chunk() const {
  return 1 + kMinWork / (4 * channels_);
}

template <class T>
void LayerNorm<T>::forward(CMap<T> x, Mat<T>& y, Cache<T>& c) const {
  prepare(x, y, c);
  const Eigen::Index C = channels_;
  parallel_chunks(x.size() / C, min_chunk(), [&](int, Eigen::Index j0, Eigen::Index j1) {
    forward_groups(x.data() + j0 * C, y.data() + j0 * C, c, j0, j1);
  });
}

template <class T>
void LayerNorm<T>::backward_groups(const T* x, const T* y, const T* dy, T* dx, T* dgamma, T* dbeta,
                                   const Cache<T>& c, Eigen::Index j0, Eigen::Index j1) const {
  with_layernorm_kind(channels_, relu_, [&](auto cc, auto relu) {
    layernorm_backward_cols<T, decltype(cc)::value, decltype(relu)::value>(
        dy, x, y, c.m0.data() + j0, c.m1.data() + j0, gamma_.value.data(), dx, dgamma, dbeta, channels_, j1 - j0);
  });
}

template <class T>
void LayerNorm<T>::backward(CMap<T> x, const Mat<T>& y, const Mat<T>& dy, Mat<T>* dx, Cache<T>& c) {
  const Eigen::Index C = channels_, N = dy.size() / C;
  if (dx) dx->resize(dy.rows(), dy.cols());
  const int nt = nn_threads();
  c.parts.resize(2 * size_t(nt));
  for (auto& p : c.parts) p.setZero(C, 1);
  parallel_chunks(N, min_chunk(), [&](int t, Eigen::Index j0, Eigen::Index j1) {
    backward_groups(x.data() + j0 * C, y.data() + j0 * C, dy.data() + j0 * C, dx ? dx->data() + j0 * C : nullptr,
                    c.parts[size_t(t)].data(), c.parts[size_t(nt + t)].data(), c, j0, j1);
  });
  for (int t = 0; t < nt; ++t) {
    gamma_.grad.col(0) += c.parts[size_t(t)];
    beta_.grad.col(0) += c.parts[size_t(nt + t)];
  }
}

// ---------------------------------------------------------------- Conv2d + LayerNorm
namespace {

// Samples per group of the fused pair: about 256 KB of conv output, so that a group's output
// (and its input) stay in the core's cache between the two layers' kernels.
Eigen::Index fused_group(Eigen::Index out_size) {
  return std::max<Eigen::Index>(1, (Eigen::Index(256) << 10) / (out_size * Eigen::Index(sizeof(float))));
}

// Whether a conv of geometry g (padding pad) and a LayerNorm (channels, size) make a fusable pair.
bool conv_layernorm_pair(const kernels::ConvGeom& g, int pad, Eigen::Index ln_channels, Eigen::Index ln_size,
                         bool want_dx) {
  return kernels::conv_direct_supported(g, pad) && (!want_dx || kernels::conv_direct_input_supported(g)) &&
         ln_channels == g.Co && ln_size == g.out_size();
}

}  // namespace

template <class T>
bool forward_conv_layernorm(const Layer<T>& conv_layer, const Layer<T>& ln_layer, CMap<T> x, Mat<T>& y_conv,
                            Mat<T>& y_ln, Cache<T>& c_ln) {
  if constexpr (!std::is_same_v<T, float>) {
    return false;
  } else {
    const auto* conv = dynamic_cast<const Conv2d<T>*>(&conv_layer);
    const auto* ln = dynamic_cast<const LayerNorm<T>*>(&ln_layer);
    if (!conv || !ln) return false;
    const kernels::ConvGeom g = conv_geom(conv->in_, conv->out_, conv->k_, conv->stride_);
    if (!conv_layernorm_pair(g, conv->pad_, ln->channels_, ln->size_, false)) return false;
    check_input("conv2d", x.rows(), conv->in_size());
    const Eigen::Index B = x.cols(), P = Eigen::Index(g.Ho) * g.Wo, in = g.in_size(), out = g.out_size();
    y_conv.resize(out, B);
    ln->prepare(cmap(y_conv), y_ln, c_ln);
    const Eigen::Index G = fused_group(out);
    parallel_chunks(B, conv->min_chunk(), [&](int, Eigen::Index b, Eigen::Index e) {
      for (Eigen::Index s0 = b; s0 < e; s0 += G) {
        const Eigen::Index s1 = std::min(e, s0 + G);
        kernels::conv_forward_direct(g, x.data() + s0 * in, conv->w_.value.data(), conv->b_.value.data(),
                                     y_conv.data() + s0 * out, 0, s1 - s0);
        ln->forward_groups(y_conv.data() + s0 * out, y_ln.data() + s0 * out, c_ln, s0 * P, s1 * P);
      }
    });
    return true;
  }
}

template <class T>
bool backward_conv_layernorm(Layer<T>& conv_layer, Layer<T>& ln_layer, CMap<T> x, const Mat<T>& y_conv,
                             const Mat<T>& y_ln, const Mat<T>& dy, Mat<T>* dx, Cache<T>& c_conv, Cache<T>& c_ln) {
  if constexpr (!std::is_same_v<T, float>) {
    return false;
  } else {
    auto* conv = dynamic_cast<Conv2d<T>*>(&conv_layer);
    auto* ln = dynamic_cast<LayerNorm<T>*>(&ln_layer);
    if (!conv || !ln) return false;
    const kernels::ConvGeom g = conv_geom(conv->in_, conv->out_, conv->k_, conv->stride_);
    if (!conv_layernorm_pair(g, conv->pad_, ln->channels_, ln->size_, dx != nullptr)) return false;
    const Eigen::Index B = dy.cols(), P = Eigen::Index(g.Ho) * g.Wo, N = B * P, in = g.in_size(), out = g.out_size();
    const Eigen::Index Co = g.Co, K = conv->w_.value.cols();
    // The fused pass cuts the batch into the conv's sample chunks; LayerNorm::backward cuts the N
    // pixels into its own. Their gamma/beta partial sums are the same bits only when the cuts
    // coincide (a batch the threads divide, e.g. 128 on 2).
    const Eigen::Index min_conv = conv->min_chunk(), min_ln = ln->min_chunk();
    const int t_conv = chunk_count(B, min_conv), t_ln = chunk_count(N, min_ln);
    if (t_conv != t_ln) return false;
    for (int i = 1; i < t_conv; ++i)
      if ((B * i / t_conv) * P != N * i / t_conv) return false;
    const int nt = nn_threads();
    c_conv.parts.resize(4 * size_t(nt));
    c_ln.parts.resize(2 * size_t(nt));
    for (int i = 0; i < nt; ++i) {
      c_conv.parts[nt + i].setZero(Co, K);
      c_conv.parts[2 * nt + i].setZero(Co, 1);
      c_ln.parts[size_t(i)].setZero(Co, 1);
      c_ln.parts[size_t(nt + i)].setZero(Co, 1);
    }
    if (dx) {
      dx->resize(in, B);
      c_conv.m0.resize(K * Co, 1);
      kernels::conv_transpose_weights(g, conv->w_.value.data(), c_conv.m0.data());
    }
    const Eigen::Index G = fused_group(out);
    parallel_chunks(B, min_conv, [&](int t, Eigen::Index b, Eigen::Index e) {
      Mat<T>& d_conv = c_conv.parts[3 * nt + t];  // dL/d(conv output) of one group
      d_conv.resize(out, G);
      for (Eigen::Index s0 = b; s0 < e; s0 += G) {
        const Eigen::Index s1 = std::min(e, s0 + G), n = s1 - s0;
        ln->backward_groups(y_conv.data() + s0 * out, y_ln.data() + s0 * out, dy.data() + s0 * out, d_conv.data(),
                            c_ln.parts[size_t(t)].data(), c_ln.parts[size_t(nt + t)].data(), c_ln, s0 * P, s1 * P);
        kernels::conv_backward_weights_direct(g, x.data() + s0 * in, d_conv.data(), c_conv.parts[nt + t].data(),
                                              c_conv.parts[2 * nt + t].data(), 0, n);
        if (dx) kernels::conv_backward_input_direct(g, d_conv.data(), c_conv.m0.data(), dx->data() + s0 * in, 0, n);
      }
    });
    for (int i = 0; i < nt; ++i) {
      ln->gamma_.grad.col(0) += c_ln.parts[size_t(i)];
      ln->beta_.grad.col(0) += c_ln.parts[size_t(nt + i)];
      conv->w_.grad += c_conv.parts[nt + i];
      conv->b_.grad += c_conv.parts[2 * nt + i];
    }
    return true;
  }
}

template bool forward_conv_layernorm<float>(const Layer<float>&, const Layer<float>&, CMap<float>, Mat<float>&,
                                            Mat<float>&, Cache<float>&);
template bool forward_conv_layernorm<double>(const Layer<double>&, const Layer<double>&, CMap<double>, Mat<double>&,
                                             Mat<double>&, Cache<double>&);
template bool backward_conv_layernorm<float>(Layer<float>&, Layer<float>&, CMap<float>, const Mat<float>&,
                                             const Mat<float>&, const Mat<float>&, Mat<float>*, Cache<float>&,
                                             Cache<float>&);
template bool backward_conv_layernorm<double>(Layer<double>&, Layer<double>&, CMap<double>, const Mat<double>&,
                                              const Mat<double>&, const Mat<double>&, Mat<double>*, Cache<double>&,
                                              Cache<double>&);

// ---------------------------------------------------------------- Activation
template <class T>
std::string Activation<T>::kind() const {
  switch (act_) {
    case Act::kRelu: return "relu";
    case Act::kElu: return "elu";
    case Act::kTanh: return "tanh";
    default: return "identity";
  }
}

template <class T>
void Activation<T>::forward(CMap<T> x, Mat<T>& y, Cache<T>&) const {
  check_input(kind().c_str(), x.rows(), size_);
  y.resize(x.rows(), x.cols());
  parallel_chunks(x.cols(), 1 + kMinWork / x.rows(), [&](int, Eigen::Index b, Eigen::Index e) {
    const auto xa = x.middleCols(b, e - b).array();
    auto ya = y.middleCols(b, e - b).array();
    switch (act_) {
      case Act::kRelu: ya = xa.max(T(0)); break;
      // max(x, 0) + (exp(min(x, 0)) - 1): ELU in SIMD ops only (Eigen's select is scalar and
      // took libm's expf on every element); exact for x > 0, since exp(0) - 1 is 0.
      case Act::kElu: ya = xa.max(T(0)) + (xa.min(T(0)).exp() - T(1)); break;
      case Act::kTanh: ya = xa.tanh(); break;
      default: ya = xa; break;
    }
  });
}

template <class T>
void Activation<T>::backward(CMap<T>, const Mat<T>& y, const Mat<T>& dy, Mat<T>* dx, Cache<T>&) {
  if (!dx) return;
  dx->resize(dy.rows(), dy.cols());
  parallel_chunks(dy.cols(), 1 + kMinWork / dy.rows(), [&](int, Eigen::Index b, Eigen::Index e) {
    const auto ya = y.middleCols(b, e - b).array();
    const auto ga = dy.middleCols(b, e - b).array();
    auto da = dx->middleCols(b, e - b).array();
    switch (act_) {
      case Act::kRelu: da = (ya > T(0)).select(ga, T(0)); break;
      case Act::kElu: da = ga * (ya.min(T(0)) + T(1)); break;  // 1 for y > 0, else y + 1 = exp(x)
      case Act::kTanh: da = ga * (T(1) - ya.square()); break;
      default: da = ga; break;
    }
  });
}

template class Linear<float>;
template class Linear<double>;
template class Conv2d<float>;
template class Conv2d<double>;
template class LayerNorm<float>;
template class LayerNorm<double>;
template class Activation<float>;
template class Activation<double>;

}  // namespace lane::nn
