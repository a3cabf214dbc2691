#include <gtest/gtest.h>

#include <cmath>

#include "tests/nn/gradcheck.h"

namespace lane::nn {
namespace {

TEST(Adam, MatchesHandComputedSteps) {
  Param<double> p("p", 1, 1);
  p.value(0) = 1.0;
  Adam<double>::Options o;
  o.lr = 0.1;
  Adam<double> adam({&p}, o);
  // t=1, g=0.5: m=0.05, v=0.00025, mhat=0.5, vhat=0.25 -> p = 1 - 0.1 * 0.5/(0.5 + 1e-8)
  p.grad(0) = 0.5;
  adam.step();
  EXPECT_NEAR(p.value(0), 0.900000002, 1e-12);
  // t=2, g=-1: m=-0.055, v=0.00124975, mhat=-0.289474, vhat=0.625188 -> p = 0.9366103542
  p.grad(0) = -1.0;
  adam.step(/*zero_grad=*/true);
  EXPECT_NEAR(p.value(0), 0.9366103542405654, 1e-9);
  EXPECT_EQ(p.grad(0), 0.0);
  EXPECT_EQ(adam.steps(), 2);
}

TEST(Adam, StateRestoresTheSameTrajectory) {
  // step once, checkpoint (params + moments + step count), step again; a restored copy steps the same
  Param<float> p("p", 2, 1), q("p", 2, 1);
  p.value << 1, -1;
  Adam<float> a({&p});
  p.grad << 0.3f, -0.2f;
  a.step(true);
  const auto params = serialize_params<float>({&p});
  const auto moments = serialize_params(a.state());
  EXPECT_EQ(a.state()[1]->name, "p.adam_v");
  Adam<float> b({&q});
  deserialize_params(params, ParamList<float>{&q});
  deserialize_params(moments, b.state());
  b.set_steps(a.steps());
  p.grad << -0.5f, 0.1f;
  q.grad = p.grad;
  a.step();
  b.step();
  EXPECT_TRUE(p.value == q.value) << p.value.transpose() << " vs " << q.value.transpose();
}

TEST(Adam, ClipsByGlobalNorm) {
  // Two steps with grads (3,4) (norm 5) clipped to 1 equal two steps with grads (0.6, 0.8).
  Param<double> a("a", 2, 1), b("b", 2, 1);
  Adam<double>::Options o;
  o.clip_norm = 1.0;
  Adam<double> clipped({&a}, o);
  Adam<double> plain({&b});
  for (int k = 0; k < 2; ++k) {
    a.grad << 3.0 * (k + 1), 4.0 * (k + 1);
    b.grad << 0.6, 0.8;
    clipped.step();
    plain.step();
  }
  EXPECT_NEAR(clipped.last_grad_norm(), 10.0, 1e-12);
  EXPECT_TRUE(a.value.isApprox(b.value, 1e-6)) << a.value.transpose() << " vs " << b.value.transpose();
  EXPECT_NEAR(grad_norm<double>({&a}), 10.0, 1e-12);
}

TEST(Polyak, AveragesAndChecksShapes) {
  Param<float> t("t", 2, 1), s("s", 2, 1), bad("bad", 3, 1);
  t.value << 0, 10;
  s.value << 1, 20;
  polyak_update<float>({&t}, {&s}, 0.1f);
  EXPECT_FLOAT_EQ(t.value(0), 0.1f);
  EXPECT_FLOAT_EQ(t.value(1), 11.f);
  EXPECT_THROW(polyak_update<float>({&t}, {&bad}, 0.1f), ShapeError);
  copy_params<float>({&t}, {&s});
  EXPECT_TRUE(t.value == s.value);
  EXPECT_THROW(copy_params<float>({&t, &s}, {&s}), ShapeError);
}

TEST(Regression, MlpFitsKnownFunction) {
  // y = sin(2 x0) + 0.5 x1^2 on [-1, 1]^2; MLP 2-64-64-1 with Adam, full-batch on 256 points.
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  const int n = 256;
  Matf x(2, n), y(1, n);
  for (int i = 0; i < n; ++i) {
    x(0, i) = u(rng);
    x(1, i) = u(rng);
    y(0, i) = std::sin(2 * x(0, i)) + 0.5f * x(1, i) * x(1, i);
  }
  auto net = make_mlp<float>("f", 2, {64, 64}, 1);
  net.init(rng);
  Adam<float> adam(net.params());
  Sequential<float>::Workspace ws;
  Matf d;
  const float first = mse(net.forward(x, ws), y, &d);
  float last = first;
  for (int it = 0; it < 1500; ++it) {
    last = mse(net.forward(x, ws), y, &d);
    net.backward(d, ws);
    adam.step(true);
  }
  EXPECT_GT(first, 0.1f);
  EXPECT_LT(last, 2e-3f) << "first " << first;
}

}  // namespace
}  // namespace lane::nn
