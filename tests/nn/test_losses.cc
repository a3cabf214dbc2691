#include <gtest/gtest.h>

#include <cmath>

#include "tests/nn/gradcheck.h"

namespace lane::nn {
namespace {

using testing::numeric_grad;
using testing::random_mat;
using testing::rel_err;

const double kHalfLog2Pi = 0.5 * std::log(2 * M_PI);

TEST(Mse, ValueAndGradientByHand) {
  Matd p(2, 1), t(2, 1), d;
  p << 1, 3;
  t << 0, 1;
  EXPECT_DOUBLE_EQ(mse(p, t, &d), 2.5);  // (1 + 4) / 2
  EXPECT_DOUBLE_EQ(d(0), 1.0);           // 2 * 1 / 2
  EXPECT_DOUBLE_EQ(d(1), 2.0);
}

TEST(GaussianLogProb, ByHand) {
  Matd x(2, 1), mu(2, 1), ls(2, 1), lp;
  x << 1, 0;
  mu << 1, 2;
  ls << 0, std::log(2.0);  // sigma 1 and 2
  gaussian_log_prob(x, mu, ls, lp);
  // dim0: -0.5*0 - 0 - c ; dim1: -0.5*(2/2)^2 - log 2 - c
  EXPECT_NEAR(lp(0), -0.5 - std::log(2.0) - 2 * kHalfLog2Pi, 1e-12);
}

TEST(GaussianLogProb, GradCheck) {
  std::mt19937 rng(1);
  Matd x = random_mat(3, 4, rng), mu = random_mat(3, 4, rng), ls = random_mat(3, 4, rng, 0.5);
  const Matd r = random_mat(1, 4, rng);
  Matd lp, dx, dmu, dls;
  auto f = [&] {
    gaussian_log_prob(x, mu, ls, lp);
    return lp.cwiseProduct(r).sum();
  };
  gaussian_log_prob_backward(x, mu, ls, r, &dx, &dmu, &dls);
  EXPECT_LT(rel_err(dx, numeric_grad(x, f)), 1e-6);
  EXPECT_LT(rel_err(dmu, numeric_grad(mu, f)), 1e-6);
  EXPECT_LT(rel_err(dls, numeric_grad(ls, f)), 1e-6);
}

TEST(KlDiagGaussian, ByHand) {
  Matd m1(1, 3), l1(1, 3), m2(1, 3), l2(1, 3), kl;
  m1 << 0, 1, 0;
  l1 << 0, 0, std::log(2.0);
  m2 << 0, 0, 0;
  l2 << 0, 0, 0;
  kl_diag_gaussian(Matd(m1.col(0)), Matd(l1.col(0)), Matd(m2.col(0)), Matd(l2.col(0)), kl);
  EXPECT_NEAR(kl(0), 0.0, 1e-15);  // identical
  kl_diag_gaussian(Matd(m1.col(1)), Matd(l1.col(1)), Matd(m2.col(1)), Matd(l2.col(1)), kl);
  EXPECT_NEAR(kl(0), 0.5, 1e-15);  // mean off by one sigma
  kl_diag_gaussian(Matd(m1.col(2)), Matd(l1.col(2)), Matd(m2.col(2)), Matd(l2.col(2)), kl);
  EXPECT_NEAR(kl(0), -std::log(2.0) + 2.0 - 0.5, 1e-15);  // s1 = 2, s2 = 1
}

TEST(KlDiagGaussian, GradCheck) {
  std::mt19937 rng(2);
  Matd m1 = random_mat(4, 3, rng), l1 = random_mat(4, 3, rng, 0.5), m2 = random_mat(4, 3, rng),
       l2 = random_mat(4, 3, rng, 0.5);
  const Matd r = random_mat(1, 3, rng);
  Matd kl, d1, d2, d3, d4;
  auto f = [&] {
    kl_diag_gaussian(m1, l1, m2, l2, kl);
    return kl.cwiseProduct(r).sum();
  };
  kl_diag_gaussian_backward(m1, l1, m2, l2, r, &d1, &d2, &d3, &d4);
  EXPECT_LT(rel_err(d1, numeric_grad(m1, f)), 1e-6);
  EXPECT_LT(rel_err(d2, numeric_grad(l1, f)), 1e-6);
  EXPECT_LT(rel_err(d3, numeric_grad(m2, f)), 1e-6);
  EXPECT_LT(rel_err(d4, numeric_grad(l2, f)), 1e-6);
}

TEST(TanhGaussian, LogProbByHand) {
  // A = 1, lo = -2, hi = 2, raw log-std 0 -> log_std = 0 (sigma 1); mu = 0.3, eps = 0.5 -> u = 0.8.
  TanhGaussian<double> head(1, -2.0, 2.0);
  Matd out(2, 1), eps(1, 1), a, lp;
  out << 0.3, 0.0;
  eps << 0.5;
  TanhGaussian<double>::Cache c;
  head.sample_with(out, eps, a, lp, c);
  EXPECT_NEAR(a(0), std::tanh(0.8), 1e-15);
  const double want = -0.5 * 0.25 - 0.0 - kHalfLog2Pi - std::log(1 - std::tanh(0.8) * std::tanh(0.8));
  EXPECT_NEAR(lp(0), want, 1e-12);
  Matd m;
  head.mean(out, m);
  EXPECT_NEAR(m(0), std::tanh(0.3), 1e-15);
}

TEST(TanhGaussian, StableForLargeU) {
  TanhGaussian<float> head(1, -5.f, 2.f);
  Matf out(2, 1), eps(1, 1), a, lp;
  out << 40.f, 0.f;
  eps << 0.f;
  TanhGaussian<float>::Cache c;
  head.sample_with(out, eps, a, lp, c);
  EXPECT_TRUE(std::isfinite(lp(0)));
  // log(1 - tanh(40)^2) ~ 2 (log 2 - 40)
  const float ls = -5.f + 0.5f * 7.f;
  EXPECT_NEAR(lp(0), -ls - float(kHalfLog2Pi) - 2.f * (std::log(2.f) - 40.f), 1e-3);
}

TEST(TanhGaussian, GradCheckThroughSample) {
  std::mt19937 rng(3);
  const int A = 3, B = 4;
  TanhGaussian<double> head(A, -5.0, 2.0);
  Matd out = random_mat(2 * A, B, rng);
  const Matd eps = random_mat(A, B, rng), ra = random_mat(A, B, rng), rl = random_mat(1, B, rng);
  Matd a, lp, dout;
  TanhGaussian<double>::Cache c;
  auto f = [&] {
    head.sample_with(out, eps, a, lp, c);
    return a.cwiseProduct(ra).sum() + lp.cwiseProduct(rl).sum();
  };
  f();
  head.backward(ra, rl, c, dout);
  EXPECT_LT(rel_err(dout, numeric_grad(out, f)), 1e-6);
}

TEST(TanhGaussian, SampleIsSeededAndBounded) {
  TanhGaussian<float> head(7);
  Matf out = Matf::Zero(14, 64), a1, a2, lp;
  out.bottomRows(7).setConstant(0.8f);  // log_std = -10 + 6 (tanh(0.8) + 1) ~ 0: sigma ~ 1
  TanhGaussian<float>::Cache c;
  std::mt19937 r1(9), r2(9);
  head.sample(out, r1, a1, lp, c);
  head.sample(out, r2, a2, lp, c);
  EXPECT_TRUE(a1 == a2);
  EXPECT_LT(a1.cwiseAbs().maxCoeff(), 1.f);
  EXPECT_GT(a1.cwiseAbs().maxCoeff(), 0.1f);  // not all zero: noise was applied
}

}  // namespace
}  // namespace lane::nn
