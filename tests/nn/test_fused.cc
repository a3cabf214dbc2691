// The fused Conv2d + per-pixel LayerNorm pass (layers.h, forward_conv_layernorm /
// backward_conv_layernorm), which Sequential uses for the policy encoder's ReLU(LayerNorm(conv)):
// it must give the bits of the two layers run one after the other, forward and backward.
#include <gtest/gtest.h>

#include <cstring>

#include "core/nn/conv_kernels.h"
#include "core/nn/nn.h"
#include "tests/nn/gradcheck.h"

namespace lane::nn {
namespace {

using testing::random_mat;

bool same_bits(const Matf& a, const Matf& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), sizeof(float) * size_t(a.size())) == 0;
}

// The policy encoder's shape: two (conv, LayerNorm over channels + ReLU) pairs, flatten, fc, LayerNorm.
Sequential<float> encoder(std::mt19937& rng) {
  Sequential<float> net("enc");
  ImageShape shape{32, 32, 6};
  for (int i = 0; i < 2; ++i) {
    auto conv = std::make_unique<Conv2d<float>>(shape, 32, 3, 2, Padding::kValid, "c" + std::to_string(i));
    shape = conv->out_shape();
    net.add(std::move(conv));
    net.emplace<LayerNorm<float>>(shape.size(), shape.channels, 1e-5f, "ln" + std::to_string(i), true);
  }
  net.emplace<Flatten<float>>(shape.size());
  net.emplace<Linear<float>>(shape.size(), 10, "fc");
  net.emplace<LayerNorm<float>>(10, 10);
  net.init(rng);
  for (auto* p : net.params()) p->value += 0.1f * random_mat(p->value.rows(), p->value.cols(), rng).cast<float>();
  return net;
}

struct Result {
  Matf y, dx;
  std::vector<Matf> grads;
};

// Sequential's forward and backward (the fused pairs where they qualify).
Result run_sequential(Sequential<float>& net, const Matf& x, const Matf& dy, bool want_dx,
                      Sequential<float>::Workspace& ws) {
  net.zero_grad();
  Result r;
  r.y = net.forward(x, ws);
  const Matf* dx = net.backward(dy, ws, want_dx);
  if (dx) r.dx = *dx;
  for (auto* p : net.params()) r.grads.push_back(p->grad);
  return r;
}

// The same layers called one at a time, each with its own cache: the reference.
Result run_layer_by_layer(Sequential<float>& net, const Matf& x, const Matf& dy, bool want_dx) {
  net.zero_grad();
  const size_t n = net.size();
  std::vector<Matf> out(n), grad(n);
  std::vector<Cache<float>> cache(n);
  for (size_t i = 0; i < n; ++i) net.layer(i).forward(i == 0 ? cmap(x) : cmap(out[i - 1]), out[i], cache[i]);
  const Matf* g = &dy;
  for (size_t i = n; i-- > 0;) {
    net.layer(i).backward(i == 0 ? cmap(x) : cmap(out[i - 1]), out[i], *g, i > 0 || want_dx ? &grad[i] : nullptr,
                          cache[i]);
    g = &grad[i];
  }
  Result r{out.back(), grad[0], {}};
  for (auto* p : net.params()) r.grads.push_back(p->grad);
  return r;
}

void expect_same(const Result& a, const Result& b) {
  EXPECT_TRUE(same_bits(a.y, b.y));
  EXPECT_TRUE(same_bits(a.dx, b.dx));
  ASSERT_EQ(a.grads.size(), b.grads.size());
  for (size_t i = 0; i < a.grads.size(); ++i) EXPECT_TRUE(same_bits(a.grads[i], b.grads[i])) << "gradient " << i;
}

// Each case against the layers run one at a time, to the bit, and whether each pair's backward
// ran fused (then the LayerNorm's input gradient is never written). Forward is fused at any
// batch. Backward is fused where the conv's sample chunks and the LayerNorm's pixel chunks (at
// least 1,025 pixels each) coincide: one thread; or 2 threads on an even batch with pixels for
// 2 LayerNorm chunks (the first pair: 15 x 15 pixels a sample, batch >= 10; the second: 7 x 7,
// batch >= 42). The first conv's input has 6 channels, which the direct input-gradient kernel
// does not take: with dx wanted, that pair runs apart.
TEST(ConvLayerNorm, FusedPairGivesTheBitsOfTheLayersOneAfterTheOther) {
  if (!kernels::conv_direct_supported({32, 32, 6, 15, 15, 32, 3, 2}, 0)) GTEST_SKIP() << "no direct conv kernels";
  struct Case {
    int threads, batch;
    bool want_dx, first_fused, second_fused;
  };
  const Case cases[] = {{1, 15, true, false, true},  {1, 15, false, true, true},  {2, 64, false, true, true},
                        {2, 63, false, false, false}, {2, 16, false, true, false}, {2, 1, true, false, true}};
  std::mt19937 rng(3);
  Sequential<float> net = encoder(rng);
  for (const Case& c : cases) {
    SCOPED_TRACE("threads " + std::to_string(c.threads) + ", batch " + std::to_string(c.batch) +
                 (c.want_dx ? ", dx" : ""));
    set_num_threads(c.threads);
    const Matf x = random_mat(net.in_size(), c.batch, rng).cast<float>();
    const Matf dy = random_mat(net.out_size(), c.batch, rng).cast<float>();
    Sequential<float>::Workspace ws;
    const Result fused = run_sequential(net, x, dy, c.want_dx, ws);
    expect_same(fused, run_layer_by_layer(net, x, dy, c.want_dx));
    EXPECT_EQ(ws.grad[1].size() == 0, c.first_fused);
    EXPECT_EQ(ws.grad[3].size() == 0, c.second_fused);
  }
  set_num_threads(1);
}

// The pair is fused only as a conv followed by a LayerNorm over its output channels: a LayerNorm
// over all features after a conv runs as its own layer, and gives the same results as before.
TEST(ConvLayerNorm, OtherLayerNormsAfterAConvRunAlone) {
  std::mt19937 rng(4);
  Sequential<float> net("n");
  net.emplace<Conv2d<float>>(ImageShape{9, 9, 8}, 8, 3, 1, Padding::kValid, "c");
  net.emplace<LayerNorm<float>>(7 * 7 * 8, 7 * 7 * 8, 1e-5f, "ln", true);
  net.init(rng);
  const Matf x = random_mat(net.in_size(), 4, rng).cast<float>();
  const Matf dy = random_mat(net.out_size(), 4, rng).cast<float>();
  Sequential<float>::Workspace ws;
  const Result seq = run_sequential(net, x, dy, true, ws);
  expect_same(seq, run_layer_by_layer(net, x, dy, true));
  EXPECT_GT(ws.grad[1].size(), 0);
}

}  // namespace
}  // namespace lane::nn
