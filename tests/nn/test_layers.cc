#include <gtest/gtest.h>

#include <thread>
#include <utility>

#include "core/nn/conv_kernels.h"
#include "core/nn/conv_kernels_bf16.h"
#include "core/nn/parallel.h"
#include "tests/nn/gradcheck.h"

namespace lane::nn {
namespace {

using testing::check_network;
using testing::random_mat;

TEST(Linear, ForwardByHand) {
  Linear<double> fc(2, 2);
  fc.weight().value << 1, 2, 3, 4;
  fc.bias().value << 1, -1;
  Matd x(2, 2);
  x << 1, 0, 1, 2;  // samples (1,1) and (0,2)
  Matd y;
  Cache<double> c;
  fc.forward(cmap(x), y, c);
  Matd want(2, 2);
  want << 4, 5, 6, 7;
  EXPECT_TRUE(y.isApprox(want)) << y;
}

TEST(Linear, GradCheck) {
  std::mt19937 rng(1);
  Sequential<double> net("n");
  net.emplace<Linear<double>>(5, 3);
  net.init(rng);
  check_network(net, 4, rng);
}

TEST(Linear, WrongInputSizeThrows) {
  Linear<float> fc(3, 2);
  Matf x = Matf::Zero(4, 1), y;
  Cache<float> c;
  EXPECT_THROW(fc.forward(cmap(x), y, c), ShapeError);
}

TEST(Activation, GradCheckEach) {
  for (Act a : {Act::kRelu, Act::kElu, Act::kTanh}) {
    std::mt19937 rng(2);
    Sequential<double> net("n");
    net.emplace<Linear<double>>(4, 6);
    net.emplace<Activation<double>>(a, 6);
    net.emplace<Linear<double>>(6, 2);
    net.init(rng);
    check_network(net, 5, rng);
  }
}

TEST(Activation, ValuesByHand) {
  Matd x(4, 1), y;
  x << -1, 0.5, 2, -0.1;
  Cache<double> c;
  Activation<double>(Act::kRelu, 4).forward(cmap(x), y, c);
  EXPECT_DOUBLE_EQ(y(0), 0);
  EXPECT_DOUBLE_EQ(y(2), 2);
  Activation<double>(Act::kElu, 4).forward(cmap(x), y, c);
  EXPECT_NEAR(y(0), std::exp(-1.0) - 1, 1e-15);
  EXPECT_DOUBLE_EQ(y(1), 0.5);
  Activation<double>(Act::kTanh, 4).forward(cmap(x), y, c);
  EXPECT_NEAR(y(2), std::tanh(2.0), 1e-15);
}

TEST(LayerNorm, ForwardByHand) {
  LayerNorm<double> ln(3, 3, 0.0);
  Matd x(3, 1), y;
  x << 1, 2, 3;  // mean 2, var 2/3
  Cache<double> c;
  ln.forward(cmap(x), y, c);
  const double s = std::sqrt(1.5);
  EXPECT_NEAR(y(0), -s, 1e-12);
  EXPECT_NEAR(y(1), 0, 1e-12);
  EXPECT_NEAR(y(2), s, 1e-12);
}

TEST(LayerNorm, OverChannelsNormalizesEachPixel) {
  // 2 pixels x 2 channels (HWC): pixel 0 = (1, 3), pixel 1 = (10, 20)
  LayerNorm<double> ln(4, 2, 0.0);
  ln.gamma().value << 2, 1;
  ln.beta().value << 0, 5;
  Matd x(4, 1), y;
  x << 1, 3, 10, 20;
  Cache<double> c;
  ln.forward(cmap(x), y, c);
  Matd want(4, 1);
  want << -2, 6, -2, 6;
  EXPECT_TRUE(y.isApprox(want, 1e-12)) << y;
}

TEST(LayerNorm, GradCheckFeaturesAndChannels) {
  std::mt19937 rng(3);
  for (int channels : {6, 3, 2}) {
    Sequential<double> net("n");
    net.emplace<Linear<double>>(4, 6);
    net.emplace<LayerNorm<double>>(6, channels);
    net.emplace<Linear<double>>(6, 3);
    net.init(rng);
    // non-trivial affine parameters so their gradients matter
    auto& ln = static_cast<LayerNorm<double>&>(net.layer(1));
    ln.gamma().value = random_mat(channels, 1, rng);
    ln.beta().value = random_mat(channels, 1, rng);
    check_network(net, 3, rng);
  }
}

TEST(LayerNorm, FusedReluGradCheck) {
  std::mt19937 rng(5);
  for (auto [size, channels] : {std::pair<int, int>{6, 3}, {64, 32}}) {
    Sequential<double> net("n");
    net.emplace<Linear<double>>(4, size);
    net.emplace<LayerNorm<double>>(size, channels, 1e-5, "ln", true);
    net.emplace<Linear<double>>(size, 3);
    net.init(rng);
    auto& ln = static_cast<LayerNorm<double>&>(net.layer(1));
    ln.gamma().value = random_mat(channels, 1, rng);
    ln.beta().value = random_mat(channels, 1, rng);
    check_network(net, 3, rng);
  }
}

// The fused layer is LayerNorm then ReLU: same outputs, parameter and input gradients (float, the
// 32-channel path the encoders use, and a generic channel count).
TEST(LayerNorm, FusedReluEqualsLayerNormThenRelu) {
  std::mt19937 rng(6);
  for (int channels : {32, 5}) {
    const int size = 4 * channels, B = 7;
    LayerNorm<float> fused(size, channels, 1e-5f, "ln", true), plain(size, channels, 1e-5f, "ln");
    Activation<float> relu(Act::kRelu, size);
    fused.gamma().value = plain.gamma().value = random_mat(channels, 1, rng).cast<float>();
    fused.beta().value = plain.beta().value = random_mat(channels, 1, rng).cast<float>();
    const Matf x = random_mat(size, B, rng).cast<float>(), dy = random_mat(size, B, rng).cast<float>();
    Matf yf, yp, yr, dxf, dxr, dxp;
    Cache<float> cf, cp, cr;
    fused.forward(cmap(x), yf, cf);
    plain.forward(cmap(x), yp, cp);
    relu.forward(cmap(yp), yr, cr);
    EXPECT_TRUE(yf.isApprox(yr, 1e-6f));
    EXPECT_GT((yf.array() == 0).count(), 0);  // the ReLU cut something
    fused.backward(cmap(x), yf, dy, &dxf, cf);
    relu.backward(cmap(yp), yr, dy, &dxr, cr);
    plain.backward(cmap(x), yp, dxr, &dxp, cp);
    EXPECT_TRUE(dxf.isApprox(dxp, 1e-5f));
    EXPECT_TRUE(fused.gamma().grad.isApprox(plain.gamma().grad, 1e-5f));
    EXPECT_TRUE(fused.beta().grad.isApprox(plain.beta().grad, 1e-5f));
  }
}

// Eigen's order for the sum of 32 floats: t[i] = x[i] + x[i + 16], then the 16 halves in turn
// (i + 8, i + 4, i + 2, i + 1). With w: the dot product, t[i] = fma(x[i + 16], w[i + 16], x[i] w[i]),
// as the compiler contracts squaredNorm and dot.
float eigen_sum32(const float* x, const float* w = nullptr) {
  float t[16];
  for (int i = 0; i < 16; ++i) {
    volatile float lo = w ? x[i] * w[i] : x[i];  // rounded on its own (no contraction)
    t[i] = w ? std::fma(x[i + 16], w[i + 16], float(lo)) : float(lo) + x[i + 16];
  }
  for (int w = 8; w >= 1; w /= 2)
    for (int i = 0; i < w; ++i) t[i] = t[i] + t[i + w];
  return t[0];
}

// The float 32-channel forward pass, whatever order it takes the columns in, gives each column the
// bits of this column-by-column reference: mean = sum * (1/32), 1/std = 1/sqrt(sum of squared
// deviations * (1/32) + eps) (the sqrt Eigen's 16-lane one, which under EIGEN_FAST_MATH is a
// reciprocal-sqrt estimate and a Newton step), y = fma((x - mean) * (1/std), gamma, beta) (max 0), each operation
// rounded in the order written (the sums in Eigen's order, eigen_sum32): a faster kernel cannot
// change what is learned. 2,100 columns: blocks of 16 and 4 left over; 1 and 2 threads (the 2
// threads' chunks start mid-block, at column 1,050). The same for the backward pass.
TEST(LayerNorm, Float32KeepsTheColumnByColumnBits) {
#ifndef __AVX512F__
  GTEST_SKIP() << "the reference is the order of the AVX-512 build's 16-float packets";
#endif
  std::mt19937 rng(19);
  for (bool relu : {false, true})
    for (int threads : {1, 2}) {
      set_num_threads(threads);
      const int C = 32, B = 700;
      const float eps = 1e-5f;
      LayerNorm<float> f(3 * C, C, eps, "ln", relu);
      f.gamma().value = random_mat(C, 1, rng).cast<float>();
      f.beta().value = random_mat(C, 1, rng).cast<float>();
      Matf x = (random_mat(3 * C, B, rng) * 3.0).cast<float>();
      x.col(4).array() += 100.f;
      Matf y;
      Cache<float> c;
      f.forward(cmap(x), y, c);
      const float* g = f.gamma().value.data();
      const float* bt = f.beta().value.data();
      int bad = 0;
      for (Eigen::Index j = 0; j < 3 * B; ++j) {
        const float* xj = x.data() + j * C;
        const float mean = eigen_sum32(xj) * (1.f / 32);
        float h[32];
        for (int i = 0; i < C; ++i) h[i] = xj[i] - mean;
        Eigen::Array<float, 16, 1> ss = Eigen::Array<float, 16, 1>::Ones();  // Eigen's vector sqrt (fast math)
        ss[0] = eigen_sum32(h, h) * (1.f / 32);
        const Eigen::Array<float, 16, 1> rs = 1.f / (ss + eps).sqrt();  // whole: packets, not one scalar
        const float r = rs[0];
        bool same = c.m0(0, j) == mean && c.m1(0, j) == r;
        float worst = 0;
        for (int i = 0; i < C; ++i) {
          volatile float hr = h[i] * r;
          float want = std::fma(float(hr), g[i], bt[i]);
          if (relu) want = std::max(want, 0.f);
          same = same && y(j * C + i) == want;
          worst = std::max(worst, std::abs(y(j * C + i) - want));
        }
        if (!same && bad++ < 3)
          ADD_FAILURE() << "column " << j << ": mean " << c.m0(0, j) - mean << ", 1/std " << c.m1(0, j) - r
                        << ", outputs " << worst;
      }
      EXPECT_EQ(bad, 0) << "relu " << relu << ", threads " << threads;
      // backward (dgamma and dbeta summed column after column from zero in each thread's chunk,
      // the chunks' sums then added to the gradient in turn; LayerNorm's smallest chunk is 1,025 columns):
      // dy through the ReLU's mask, xhat = (x - mean) * (1/std), dgamma = fma(dy, xhat, dgamma),
      // dbeta += dy, dxhat = dy gamma, m1 = mean(dxhat), m2 = mean(dxhat xhat),
      // dx = fma(-xhat, m2, dxhat - m1) * (1/std)
      const Matf dy = random_mat(3 * C, B, rng).cast<float>();
      Matf dx;
      zero_grad(f.params());
      f.backward(cmap(x), y, dy, &dx, c);
      float dg[32] = {}, db[32] = {}, dg_all[32] = {}, db_all[32] = {};
      const Eigen::Index N = 3 * B;
      const int chunks = chunk_count(N, 1025);
      bad = 0;
      for (Eigen::Index j = 0; j < N; ++j) {
        for (int t = 1; t < chunks; ++t)
          if (j == N * t / chunks)
            for (int i = 0; i < C; ++i) {  // a chunk ends
              dg_all[i] += std::exchange(dg[i], 0.f);
              db_all[i] += std::exchange(db[i], 0.f);
            }
        float d[32], h[32], dxh[32];
        for (int i = 0; i < C; ++i) {
          const Eigen::Index k = j * C + i;
          d[i] = relu && !(y(k) > 0) ? 0.f : dy(k);
          h[i] = (x(k) - c.m0(0, j)) * c.m1(0, j);
          dg[i] = std::fma(d[i], h[i], dg[i]);
          db[i] = db[i] + d[i];
          volatile float p = d[i] * g[i];
          dxh[i] = p;
        }
        const float m1 = eigen_sum32(dxh) * (1.f / 32), m2 = eigen_sum32(h, dxh) * (1.f / 32);
        bool same = true;
        for (int i = 0; i < C; ++i) {
          volatile float centred = dxh[i] - m1;
          same = same && dx(j * C + i) == std::fma(-h[i], m2, float(centred)) * c.m1(0, j);
        }
        if (!same && bad++ < 3) ADD_FAILURE() << "dx of column " << j;
      }
      EXPECT_EQ(bad, 0) << "dx, relu " << relu << ", threads " << threads;
      EXPECT_EQ(chunks, threads);
      for (int i = 0; i < C; ++i) {
        EXPECT_EQ(f.gamma().grad(i), dg_all[i] + dg[i]) << i;
        EXPECT_EQ(f.beta().grad(i), db_all[i] + db[i]) << i;
      }
    }
  set_num_threads(1);
}

// The float 32-channel path (16 columns at a time with AVX-512, the rest one by one) against the
// double layer on the same numbers: 37 columns = two blocks of 16 and 5 left over; with and
// without the fused ReLU, with and without dx.
TEST(LayerNorm, Float32ChannelBlocksMatchDouble) {
  std::mt19937 rng(9);
  for (bool relu : {false, true}) {
    const int C = 32, size = C, B = 37;
    LayerNorm<float> f(size, C, 1e-5f, "ln", relu);
    LayerNorm<double> d(size, C, 1e-5, "ln", relu);
    d.gamma().value = random_mat(C, 1, rng);
    d.beta().value = random_mat(C, 1, rng);
    f.gamma().value = d.gamma().value.cast<float>();
    f.beta().value = d.beta().value.cast<float>();
    Matd x = random_mat(size, B, rng) * 3.0;
    x.col(4).array() += 100.0;  // a large mean: the variance is taken about it, not about zero
    const Matd dy = random_mat(size, B, rng);
    Matf yf, dxf;
    Matd yd, dxd;
    Cache<float> cf;
    Cache<double> cd;
    const Matf xf = x.cast<float>(), dyf = dy.cast<float>();
    f.forward(cmap(xf), yf, cf);
    d.forward(cmap(x), yd, cd);
    EXPECT_LT((yf.cast<double>() - yd).cwiseAbs().maxCoeff(), 2e-5) << relu;
    zero_grad(f.params());
    zero_grad(d.params());
    f.backward(cmap(xf), yf, dyf, &dxf, cf);
    d.backward(cmap(x), yd, dy, &dxd, cd);
    EXPECT_LT((dxf.cast<double>() - dxd).cwiseAbs().maxCoeff(), 2e-5 * (1 + dxd.cwiseAbs().maxCoeff())) << relu;
    EXPECT_LT((f.gamma().grad.cast<double>() - d.gamma().grad).cwiseAbs().maxCoeff(), 1e-4) << relu;
    EXPECT_LT((f.beta().grad.cast<double>() - d.beta().grad).cwiseAbs().maxCoeff(), 1e-4) << relu;
    Matf g_before = f.gamma().grad;
    f.backward(cmap(xf), yf, dyf, nullptr, cf);  // parameters only: the same sums added again
    EXPECT_LT((f.gamma().grad - 2 * g_before).cwiseAbs().maxCoeff(), 1e-4) << relu;
  }
}

// Direct convolution in HWC, for comparison with im2col + GEMM.
Matd naive_conv(const Matd& x, ImageShape in, const Matd& w, const Matd& b, int k, int stride, int pad,
                ImageShape out) {
  Matd y(out.size(), x.cols());
  for (Eigen::Index n = 0; n < x.cols(); ++n)
    for (int oy = 0; oy < out.height; ++oy)
      for (int ox = 0; ox < out.width; ++ox)
        for (int o = 0; o < out.channels; ++o) {
          double s = b(o);
          for (int ky = 0; ky < k; ++ky)
            for (int kx = 0; kx < k; ++kx)
              for (int c = 0; c < in.channels; ++c) {
                const int iy = oy * stride - pad + ky, ix = ox * stride - pad + kx;
                if (iy < 0 || ix < 0 || iy >= in.height || ix >= in.width) continue;
                s += w(o, (ky * k + kx) * in.channels + c) * x((iy * in.width + ix) * in.channels + c, n);
              }
          y((oy * out.width + ox) * out.channels + o, n) = s;
        }
  return y;
}

TEST(Conv2d, ForwardByHand) {
  // 3x3 single-channel image, 2x2 kernel of ones, stride 1: sums of 2x2 windows.
  Conv2d<double> conv({3, 3, 1}, 1, 2, 1, Padding::kValid);
  conv.weight().value.setOnes();
  conv.bias().value << 0.5;
  Matd x(9, 1), y;
  x << 1, 2, 3, 4, 5, 6, 7, 8, 9;
  Cache<double> c;
  conv.forward(cmap(x), y, c);
  Matd want(4, 1);
  want << 12.5, 16.5, 24.5, 28.5;
  EXPECT_TRUE(y.isApprox(want)) << y;
  EXPECT_EQ(conv.out_shape().height, 2);
}

TEST(Conv2d, ShapesMatchPyTorch) {
  // the reference encoder: 64 -> 31 -> 15 -> 7 -> 3 with k3 s2 valid
  ImageShape s{64, 64, 6};
  for (int want : {31, 15, 7, 3}) {
    Conv2d<float> c(s, 32, 3, 2, Padding::kValid);
    EXPECT_EQ(c.out_shape().height, want);
    s = c.out_shape();
  }
  Conv2d<float> same({7, 5, 2}, 4, 3, 1, Padding::kSame);
  EXPECT_EQ(same.out_shape().height, 7);
  EXPECT_EQ(same.out_shape().width, 5);
  Conv2d<float> same2({7, 5, 2}, 4, 3, 2, Padding::kSame);  // (7 + 2 - 3)/2 + 1 = 4, (5 + 2 - 3)/2 + 1 = 3
  EXPECT_EQ(same2.out_shape().height, 4);
  EXPECT_EQ(same2.out_shape().width, 3);
  EXPECT_THROW(Conv2d<float>({2, 2, 1}, 1, 3, 1, Padding::kValid), ShapeError);
}

struct ConvCase {
  ImageShape in;
  int out_c, k, stride;
  Padding pad;
};

TEST(Conv2d, MatchesDirectConvolutionAndGradChecks) {
  const ConvCase cases[] = {
      {{5, 6, 2}, 3, 3, 1, Padding::kValid}, {{7, 7, 3}, 2, 3, 2, Padding::kValid},
      {{6, 5, 2}, 3, 3, 1, Padding::kSame},  {{7, 6, 2}, 2, 3, 2, Padding::kSame},
      {{6, 6, 1}, 2, 5, 1, Padding::kSame},  {{8, 7, 2}, 2, 2, 3, Padding::kValid},
      {{4, 4, 3}, 2, 1, 1, Padding::kValid},
  };
  std::mt19937 rng(4);
  for (const auto& cc : cases) {
    auto conv = std::make_unique<Conv2d<double>>(cc.in, cc.out_c, cc.k, cc.stride, cc.pad);
    conv->init(rng);
    const int pad = cc.pad == Padding::kSame ? (cc.k - 1) / 2 : 0;
    const Matd x = random_mat(cc.in.size(), 2, rng);
    Matd y;
    Cache<double> c;
    conv->forward(cmap(x), y, c);
    const Matd want = naive_conv(x, cc.in, conv->weight().value, conv->bias().value, cc.k, cc.stride, pad,
                                 conv->out_shape());
    EXPECT_TRUE(y.isApprox(want, 1e-12)) << "k" << cc.k << " s" << cc.stride;
    Sequential<double> net("n");
    net.add(std::move(conv));
    check_network(net, 2, rng);
  }
}

TEST(Conv2d, ThreadCountDoesNotChangeResults) {
  std::mt19937 rng(9);
  Conv2d<float> conv({20, 20, 6}, 8, 3, 2, Padding::kSame);
  conv.init(rng);
  const Matf x = random_mat(conv.in_size(), 16, rng).cast<float>();
  const Matf dy = random_mat(conv.out_size(), 16, rng).cast<float>();
  Matf y1, y2, dx1, dx2;
  Cache<float> c;
  set_num_threads(2);
  conv.forward(cmap(x), y2, c);
  conv.backward(cmap(x), y2, dy, &dx2, c);
  set_num_threads(1);
  conv.forward(cmap(x), y1, c);
  conv.backward(cmap(x), y1, dy, &dx1, c);
  EXPECT_LT((y1 - y2).cwiseAbs().maxCoeff(), 1e-5);
  EXPECT_LT((dx1 - dx2).cwiseAbs().maxCoeff(), 1e-5);
}

// The float direct kernels (core/nn/conv_kernels.h) against im2col + GEMM, on the encoders'
// geometries and the other supported channel counts: y, dW, db and dx agree to float rounding
// (|diff| <= 1e-5 of the largest magnitude; both sum the same products in different orders).
TEST(Conv2d, DirectKernelsMatchIm2colGemm) {
  struct G {
    ImageShape in;
    int co, k, stride;
  };
  const G cases[] = {{{64, 64, 6}, 32, 3, 2}, {{31, 31, 32}, 32, 3, 2}, {{15, 15, 32}, 32, 3, 2},
                     {{7, 7, 32}, 32, 3, 2},  {{12, 11, 8}, 16, 3, 1},  {{9, 10, 16}, 8, 2, 3},
                     {{13, 9, 3}, 32, 5, 1},  {{8, 8, 32}, 32, 3, 2}};  // 8x8: the last row and column get no tap
  std::mt19937 rng(12);
  for (int threads : {1, 2}) {
    set_num_threads(threads);
    for (const auto& g : cases) {
      Conv2d<float> conv(g.in, g.co, g.k, g.stride, Padding::kValid);
      conv.init(rng);
      const int B = 5;
      const Matf x = random_mat(conv.in_size(), B, rng).cast<float>();
      const Matf dy = random_mat(conv.out_size(), B, rng).cast<float>();
      Matf y[2], dx[2], dw[2], db[2];
      for (int direct : {0, 1}) {
        kernels::set_direct_conv(direct);
        Cache<float> c;
        conv.weight().grad.setConstant(0.5f);  // backward accumulates onto what is there
        conv.bias().grad.setConstant(-0.25f);
        conv.forward(cmap(x), y[direct], c);
        conv.backward(cmap(x), y[direct], dy, &dx[direct], c);
        dw[direct] = conv.weight().grad;
        db[direct] = conv.bias().grad;
      }
      kernels::set_direct_conv(true);
      auto close = [](const Matf& a, const Matf& b) {
        return (a - b).cwiseAbs().maxCoeff() <= 1e-5f * std::max(1.f, b.cwiseAbs().maxCoeff());
      };
      const std::string what = std::to_string(g.in.height) + "x" + std::to_string(g.in.width) + "x" +
                               std::to_string(g.in.channels) + " -> " + std::to_string(g.co) + " k" +
                               std::to_string(g.k) + " s" + std::to_string(g.stride) + " threads " +
                               std::to_string(threads);
      EXPECT_TRUE(close(y[1], y[0])) << what;
      EXPECT_TRUE(close(dw[1], dw[0])) << what;
      EXPECT_TRUE(close(db[1], db[0])) << what;
      EXPECT_TRUE(close(dx[1], dx[0])) << what;
    }
  }
  set_num_threads(1);
}

// Narrow float Linear layers run on the direct kernels (a 1 x 1 conv over the columns): y, dW, db
// and dx against Eigen's products, with and without dx, serial and on 2 threads.
TEST(Linear, DirectKernelsMatchEigen) {
  std::mt19937 rng(13);
  for (int threads : {1, 2}) {
    set_num_threads(threads);
    for (auto [in, out, cols] : {std::tuple<int, int, int>{32, 32, 3000}, {288, 32, 128}, {5, 16, 77}, {32, 8, 9},
                                 {7, 32, 50}}) {
      Linear<float> fc(in, out);
      fc.init(rng);
      const Matf x = random_mat(in, cols, rng).cast<float>(), dy = random_mat(out, cols, rng).cast<float>();
      for (bool want_dx : {false, true}) {
        Matf y[2], dx[2], dw[2], db[2];
        for (int direct : {0, 1}) {
          kernels::set_direct_conv(direct);
          Cache<float> c;
          fc.weight().grad.setConstant(0.5f);
          fc.bias().grad.setConstant(-0.25f);
          fc.forward(cmap(x), y[direct], c);
          fc.backward(cmap(x), y[direct], dy, want_dx ? &dx[direct] : nullptr, c);
          dw[direct] = fc.weight().grad;
          db[direct] = fc.bias().grad;
        }
        kernels::set_direct_conv(true);
        auto close = [](const Matf& a, const Matf& b) {
          return (a - b).cwiseAbs().maxCoeff() <= 1e-5f * std::max(1.f, b.cwiseAbs().maxCoeff());
        };
        const std::string what = std::to_string(in) + " -> " + std::to_string(out) + " x " + std::to_string(cols) +
                                 (want_dx ? " with dx" : "") + ", threads " + std::to_string(threads);
        EXPECT_TRUE(close(y[1], y[0])) << what;
        EXPECT_TRUE(close(dw[1], dw[0])) << what;
        EXPECT_TRUE(close(db[1], db[0])) << what;
        if (want_dx) {
          EXPECT_TRUE(close(dx[1], dx[0])) << what;
        }
      }
    }
  }
  set_num_threads(1);
}

// bfloat16 rounding, by hand: bfloat16 keeps 8 significant bits, so next to 1 its spacing is 2^-7.
// 1 + 2^-8 is halfway between 1 (0x3f80, even) and 1 + 2^-7 (0x3f81): it rounds to the even one;
// 1 + 3 * 2^-8 is halfway between 0x3f81 and 0x3f82: 0x3f82; just above a tie rounds up.
TEST(Bf16, RoundsToNearestEven) {
  EXPECT_EQ(kernels::bf16::round(1.0f), 0x3f80);
  EXPECT_EQ(kernels::bf16::round(-2.0f), 0xc000);
  EXPECT_EQ(kernels::bf16::round(1.0f + std::ldexp(1.0f, -8)), 0x3f80);
  EXPECT_EQ(kernels::bf16::round(1.0f + 3 * std::ldexp(1.0f, -8)), 0x3f82);
  EXPECT_EQ(kernels::bf16::round(1.0f + std::ldexp(1.0f, -8) + std::ldexp(1.0f, -20)), 0x3f81);
  EXPECT_EQ(kernels::bf16::round(0.1f), 0x3dcd);  // 0.1f = 0x3dcccccd: the low half 0xcccd rounds up
}

// The bfloat16 kernels (kernels::set_bf16) against the exact sums in double. Rounding x and w to
// bfloat16 (nearest even, 8 significant bits) moves each by at most u = 2^-8 of itself (1.3409
// becomes 1.34375 = 172/128), so each product by at most 2u + u^2 of itself; a product of two
// bfloat16 values is exact in fp32, and the fp32 sum of n terms (the bias included) adds at most
// n 2^-24 of the sum of their magnitudes S. So
// |y - y_exact| <= (2^-7 + 2^-16 + n 2^-24) S, S = |b| + sum |x w|, the same for dx with
// S = sum |w dy|, and for dW with S = sum |dy x| over every output pixel of every sample (n of
// them). A kernel that paired the wrong operands is off by a good part of S. The bound is also
// checked to be reached in part (the results differ from fp32: bf16 did run); the bias gradient,
// a sum of dy alone, keeps the fp32 bits. Geometries without a bf16 kernel must give the fp32 bits.
// want_dx false: no input gradient (an encoder's first layer; the direct dW kernel runs only when
// dx is not needed or has a direct kernel too).
void expect_bf16_within_bound(Layer<float>& f, Layer<double>& exact, Layer<double>& bound, int n_y, int n_dx,
                              int n_dw, bool bf16_y, bool bf16_dx, bool bf16_dw, const Matf& x, const Matf& dy,
                              const std::string& what, bool want_dx = true) {
  const Matd xe = x.cast<double>(), dye = dy.cast<double>(), xa = xe.cwiseAbs(), dya = dye.cwiseAbs();
  Matd y_exact, dx_exact, y_abs, dx_abs;
  Cache<double> ce, ca;
  for (Layer<double>* l : {&exact, &bound})
    for (auto* p : l->params()) p->grad.setZero();
  exact.forward(cmap(xe), y_exact, ce);
  exact.backward(cmap(xe), y_exact, dye, &dx_exact, ce);
  bound.forward(cmap(xa), y_abs, ca);
  bound.backward(cmap(xa), y_abs, dya, &dx_abs, ca);
  const Matd dw_exact = exact.params()[0]->grad, dw_abs = bound.params()[0]->grad;
  Matf y[2], dx[2], dw[2], db[2];
  for (int b16 : {0, 1}) {
    ASSERT_TRUE(kernels::set_bf16(b16));
    Cache<float> c;
    for (auto* p : f.params()) p->grad.setZero();
    f.forward(cmap(x), y[b16], c);
    f.backward(cmap(x), y[b16], dy, want_dx ? &dx[b16] : nullptr, c);
    dw[b16] = f.params()[0]->grad;
    db[b16] = f.params()[1]->grad;
  }
  kernels::set_bf16(false);
  auto check = [&](const Matf& got, const Matf& fp32, const Matd& ex, const Matd& abs, int n, bool bf16,
                   const char* name) {
    if (!bf16) {
      EXPECT_EQ((got - fp32).cwiseAbs().maxCoeff(), 0.f) << what << " " << name << ": no bf16 kernel, fp32 bits";
      return;
    }
    const double rel = std::ldexp(1.0, -7) + std::ldexp(1.0, -16) + n * std::ldexp(1.0, -24);
    const Matd excess = (got.cast<double>() - ex).cwiseAbs() - rel * abs;
    EXPECT_LE(excess.maxCoeff(), 1e-12) << what << " " << name;
    EXPECT_GT((got - fp32).cwiseAbs().maxCoeff(), 1e-5 * abs.maxCoeff()) << what << " " << name << ": bf16 ran";
  };
  check(y[1], y[0], y_exact, y_abs, n_y, bf16_y, "y");
  if (want_dx) check(dx[1], dx[0], dx_exact, dx_abs, n_dx, bf16_dx, "dx");
  check(dw[1], dw[0], dw_exact, dw_abs, n_dw, bf16_dw, "dW");
  EXPECT_EQ((db[1] - db[0]).cwiseAbs().maxCoeff(), 0.f) << what << " db";
}

template <class L>
void copy_to_double(L& f, Layer<double>& exact, Layer<double>& bound) {
  for (size_t i = 0; i < f.params().size(); ++i) {
    exact.params()[i]->value = f.params()[i]->value.template cast<double>();
    bound.params()[i]->value = exact.params()[i]->value.cwiseAbs();
  }
}

TEST(Conv2d, Bf16KernelsStayWithinTheirRoundingBound) {
  if (!kernels::set_bf16(true)) GTEST_SKIP() << "this build or CPU has no AVX-512 BF16 kernels";
  kernels::set_bf16(false);
  struct G {
    ImageShape in;
    int co, k, stride;
  };
  const G cases[] = {{{64, 64, 6}, 32, 3, 2}, {{31, 31, 32}, 32, 3, 2}, {{15, 15, 32}, 32, 3, 2},
                     {{7, 7, 32}, 32, 3, 2},  {{12, 11, 8}, 16, 3, 1},  {{9, 10, 16}, 16, 2, 3},
                     {{8, 8, 32}, 32, 3, 2},  {{13, 9, 3}, 32, 3, 1},   {{9, 10, 16}, 8, 2, 3}};
  std::mt19937 rng(14);
  for (int threads : {1, 2}) {
    set_num_threads(threads);
    for (const auto& g : cases) {
      Conv2d<float> conv(g.in, g.co, g.k, g.stride, Padding::kValid);
      Conv2d<double> exact(g.in, g.co, g.k, g.stride, Padding::kValid), bound(g.in, g.co, g.k, g.stride,
                                                                              Padding::kValid);
      conv.init(rng);
      copy_to_double(conv, exact, bound);
      const int B = 3;
      const Matf x = random_mat(conv.in_size(), B, rng).cast<float>();
      const Matf dy = random_mat(conv.out_size(), B, rng).cast<float>();
      const bool bf16_y = (g.co == 16 || g.co == 32) && g.k * g.in.channels % 2 == 0;
      const bool bf16_dx = g.in.channels == 16 || g.in.channels == 32;
      const bool direct_dx = bf16_dx || g.in.channels == 8;  // else no dx, as a first layer
      const std::string what = std::to_string(g.in.height) + "x" + std::to_string(g.in.width) + "x" +
                               std::to_string(g.in.channels) + " -> " + std::to_string(g.co) + " k" +
                               std::to_string(g.k) + " s" + std::to_string(g.stride) + " threads " +
                               std::to_string(threads);
      const int n_dw = B * conv.out_shape().height * conv.out_shape().width;
      expect_bf16_within_bound(conv, exact, bound, 1 + g.k * g.k * g.in.channels, g.k * g.k * g.co, n_dw, bf16_y,
                               bf16_dx, g.co == 16 || g.co == 32, x, dy, what, direct_dx);
    }
  }
  set_num_threads(1);
}

// The same for narrow Linear layers (a 1 x 1 conv over the columns: the broadcast decoder's
// 32 x 32 layer), one with an odd input size, which has no bf16 forward kernel, and wide ones
// (outputs a multiple of 32: the embedder's 1536 -> 256 first layer, an odd column count that
// leaves a tile with a missing pair, an input size that is not a multiple of 16), whose forward
// pass and weight gradient are bf16 and whose input gradient keeps the fp32 bits; a wide layer
// with an odd input size stays fp32.
TEST(Linear, Bf16KernelsStayWithinTheirRoundingBound) {
  if (!kernels::set_bf16(true)) GTEST_SKIP() << "this build or CPU has no AVX-512 BF16 kernels";
  kernels::set_bf16(false);
  std::mt19937 rng(15);
  for (int threads : {1, 2}) {
    set_num_threads(threads);
    for (auto [in, out, cols] : {std::tuple<int, int, int>{32, 32, 3000}, {16, 32, 50}, {5, 16, 77}, {1536, 256, 131},
                                 {50, 256, 300}, {256, 384, 7}, {57, 256, 40}}) {
      Linear<float> fc(in, out);
      Linear<double> exact(in, out), bound(in, out);
      fc.init(rng);
      copy_to_double(fc, exact, bound);
      const Matf x = random_mat(in, cols, rng).cast<float>(), dy = random_mat(out, cols, rng).cast<float>();
      const std::string what = std::to_string(in) + " -> " + std::to_string(out) + " x " + std::to_string(cols) +
                               ", threads " + std::to_string(threads);
      const bool narrow = out == 8 || out == 16 || out == 32, wide = out % 32 == 0 && in % 2 == 0 && !narrow;
      const bool direct_dx = in == 8 || in == 16 || in == 32;  // else Eigen's dW and dx
      expect_bf16_within_bound(fc, exact, bound, 1 + in, out, cols, (narrow || wide) && in % 2 == 0,
                               narrow && (in == 16 || in == 32), (narrow && direct_dx) || wide, x, dy, what);
    }
  }
  set_num_threads(1);
}

TEST(Linear, ThreadCountDoesNotChangeResults) {
  // wide enough that every product is cut across 2 threads (rows, columns and batch paths)
  std::mt19937 rng(10);
  for (auto [in, out] : {std::pair<int, int>{256, 256}, {300, 8}, {8, 300}}) {
    Linear<double> fc(in, out);
    fc.init(rng);
    const Matd x = random_mat(in, 64, rng), dy = random_mat(out, 64, rng);
    Matd y[2], dx[2], dw[2];
    Cache<double> c;
    for (int t : {1, 2}) {
      set_num_threads(t);
      fc.weight().grad.setZero();
      fc.forward(cmap(x), y[t - 1], c);
      fc.backward(cmap(x), y[t - 1], dy, &dx[t - 1], c);
      dw[t - 1] = fc.weight().grad;
    }
    set_num_threads(1);
    EXPECT_TRUE(y[0].isApprox(y[1], 1e-12));
    EXPECT_TRUE(dx[0].isApprox(dx[1], 1e-12));
    EXPECT_TRUE(dw[0].isApprox(dw[1], 1e-12));
    EXPECT_TRUE(y[0].isApprox((fc.weight().value * x).colwise() + fc.bias().value.col(0), 1e-12));
  }
}

TEST(Pool, ConcurrentCallersGetCorrectResults) {
  // two threads share the 2-thread pool: whoever finds it busy runs serially, results unchanged
  std::mt19937 rng(12);
  auto net = make_mlp<float>("m", 256, {256}, 256);
  net.init(rng);
  const Matf x = random_mat(256, 64, rng).cast<float>();
  Sequential<float>::Workspace w0;
  const Matf want = net.forward(x, w0);
  set_num_threads(2);
  bool ok[2] = {true, true};
  auto work = [&](int k) {
    Sequential<float>::Workspace ws;
    for (int i = 0; i < 50; ++i) ok[k] = ok[k] && net.forward(x, ws).isApprox(want, 1e-5f);
  };
  std::thread a(work, 0), b(work, 1);
  a.join();
  b.join();
  set_num_threads(1);
  EXPECT_TRUE(ok[0] && ok[1]);
}

TEST(Sequential, ConvEncoderGradCheck) {
  std::mt19937 rng(5);
  ConvEncoderSpec spec;
  spec.input = {11, 10, 2};
  spec.filters = 3;
  spec.strides = {2, 1};
  spec.feature_dim = 4;
  spec.tanh = true;
  auto enc = make_conv_encoder<double>("enc", spec);
  enc.init(rng);
  EXPECT_EQ(enc.out_size(), 4);
  check_network(enc, 2, rng);
}

TEST(Sequential, MlpGradCheckAndNames) {
  std::mt19937 rng(6);
  auto mlp = make_mlp<double>("q1", 5, {7, 6}, 2, Act::kElu);
  mlp.init(rng);
  auto ps = mlp.params();
  ASSERT_EQ(ps.size(), 6u);
  EXPECT_EQ(ps[0]->name, "q1.0.fc.weight");
  EXPECT_EQ(ps[5]->name, "q1.4.fc.bias");
  check_network(mlp, 3, rng);
}

TEST(Sequential, MlpWithLayerNormGradCheckAndNames) {
  std::mt19937 rng(8);
  auto mlp = make_mlp<double>("q1", 5, {7, 6}, 1, Act::kRelu, /*layernorm=*/true);
  mlp.init(rng);
  ASSERT_EQ(mlp.size(), 7u);  // fc ln relu fc ln relu fc
  auto ps = mlp.params();
  ASSERT_EQ(ps.size(), 10u);
  EXPECT_EQ(ps[2]->name, "q1.1.ln.gamma");
  EXPECT_EQ(ps[9]->name, "q1.6.fc.bias");
  // Each hidden layer's pre-activation is normalized: mean 0, variance 1 per sample (gamma 1, beta 0).
  Sequential<double>::Workspace ws;
  const Matd x = random_mat(5, 3, rng) * 50.0;
  mlp.forward(x, ws);
  const Matd& ln = ws.out[1];
  for (Eigen::Index j = 0; j < ln.cols(); ++j) {
    EXPECT_NEAR(ln.col(j).mean(), 0.0, 1e-9);
    EXPECT_NEAR((ln.col(j).array() - ln.col(j).mean()).square().mean(), 1.0, 1e-3);
  }
  check_network(mlp, 3, rng);
}

TEST(Sequential, TwoForwardsOneNetworkAccumulateGradients) {
  // Q(h, a) and Q(h, pi(h)) use the same critic: two workspaces, gradients add up.
  std::mt19937 rng(7);
  auto net = make_mlp<double>("q", 3, {4}, 1);
  net.init(rng);
  const Matd x1 = random_mat(3, 2, rng), x2 = random_mat(3, 2, rng), r = Matd::Ones(1, 2);
  Sequential<double>::Workspace w1, w2;
  net.zero_grad();
  net.forward(x1, w1);
  net.forward(x2, w2);
  net.backward(r, w1);
  net.backward(r, w2);
  const Matd both = net.params()[0]->grad;
  net.zero_grad();
  Matd x12(3, 4);
  x12 << x1, x2;
  Sequential<double>::Workspace w;
  net.forward(x12, w);
  net.backward(Matd::Ones(1, 4), w);
  EXPECT_TRUE(both.isApprox(net.params()[0]->grad, 1e-12));
}

TEST(Sequential, RejectsMismatchedLayers) {
  Sequential<float> net("n");
  net.emplace<Linear<float>>(3, 4);
  EXPECT_THROW(net.emplace<Linear<float>>(5, 1), ShapeError);
}

TEST(Float, FloatNetworkAgreesWithDouble) {
  // The float build of the same layers computes the same function (to float precision).
  std::mt19937 rng(8);
  ConvEncoderSpec spec;
  spec.input = {9, 9, 2};
  spec.filters = 4;
  spec.strides = {2, 1};
  spec.feature_dim = 3;
  auto ed = make_conv_encoder<double>("e", spec);
  auto ef = make_conv_encoder<float>("e", spec);
  ed.init(rng);
  auto pd = ed.params();
  auto pf = ef.params();
  for (size_t i = 0; i < pd.size(); ++i) pf[i]->value = pd[i]->value.cast<float>();
  const Matd x = random_mat(ed.in_size(), 3, rng);
  const Matf xf = x.cast<float>();
  Sequential<double>::Workspace wd;
  Sequential<float>::Workspace wf;
  const Matd yd = ed.forward(x, wd);
  const Matf yf = ef.forward(xf, wf);
  EXPECT_LT((yf.cast<double>() - yd).cwiseAbs().maxCoeff(), 1e-4);
  ed.backward(Matd::Ones(3, 3), wd, true);
  ef.backward(Matf::Ones(3, 3), wf, true);
  EXPECT_LT((pf[0]->grad.cast<double>() - pd[0]->grad).cwiseAbs().maxCoeff(), 1e-3);
}

}  // namespace
}  // namespace lane::nn
