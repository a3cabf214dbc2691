// Closed-form full-covariance KL (Eq. 8 with A = I + u v^T): hand values, a Monte-Carlo
// estimate, and finite-difference gradients.
#include <gtest/gtest.h>

#include <Eigen/LU>

#include <cmath>
#include <random>

#include "embedder/gaussian_kl.h"

namespace lane::embedder {
namespace {

using V = KVec<double>;
using M = KMat<double>;

V randv(int k, std::mt19937& rng, double s = 1) {
  std::normal_distribution<double> n(0, s);
  V v(k);
  for (int i = 0; i < k; ++i) v[i] = n(rng);
  return v;
}

TEST(FullKl, HandValues) {
  // 1-D: KL(N(1, 4) || N(0, 1)) = 0.5 (4 + 1 - 1 + 0 - log 4) = 2 - log 2.
  V m1(1), d(1), m2(1), ls(1);
  m1 << 1;
  d << 4;
  m2 << 0;
  ls << 0;
  M a = M::Identity(1, 1);
  EXPECT_NEAR(full_kl<double>(m1, a, d, 0.0, m2, ls, nullptr), 2 - std::log(2.0), 1e-12);
  // Same distribution: 0. A = I + u v^T with u = (1,0), v = (0,1): S1 = [[1+d2, d2],[d2, d2]].
  V u(2), v(2), dd(2), mm(2), ls2(2);
  u << 1, 0;
  v << 0, 1;
  dd << 1, 1;
  mm << 0.5, -0.5;
  M aa = low_rank_a<double>(u, v);
  EXPECT_DOUBLE_EQ(aa(0, 1), 1);
  EXPECT_DOUBLE_EQ(aa.determinant(), 1 + v.dot(u));  // det(I + u v^T) = 1 + v^T u
  // S1 = [[2,1],[1,1]], det 1; S2 = I: KL = 0.5 (3 + 0 - 2 + 0 - 0) = 0.5.
  ls2 << 0, 0;
  EXPECT_NEAR(full_kl<double>(mm, aa, dd, 0.0, mm, ls2, nullptr), 0.5, 1e-12);
}

TEST(FullKl, EqualsMonteCarlo) {
  std::mt19937 rng(7);
  const int k = 4;
  V u = randv(k, rng, 0.5), v = randv(k, rng, 0.5);
  M a = low_rank_a<double>(u, v);
  V d = randv(k, rng, 0.3).array().exp().matrix();
  V m1 = randv(k, rng), m2 = randv(k, rng), ls2 = randv(k, rng, 0.3);
  const double eta = 0.01;
  const double kl = full_kl<double>(m1, a, d, eta, m2, ls2, nullptr);
  M s1 = a * d.asDiagonal() * a.transpose();
  s1.diagonal().array() += eta;
  Eigen::LLT<M> llt(s1);
  const M l = llt.matrixL();
  const double logdet1 = 2 * l.diagonal().array().log().sum();
  const V var2 = (2 * ls2.array()).exp().matrix();
  // E_{x ~ p}[log p(x) - log q(x)] by sampling; 200k samples -> standard error ~0.005.
  std::normal_distribution<double> n01(0, 1);
  double sum = 0;
  const int ns = 200000;
  for (int i = 0; i < ns; ++i) {
    V e(k);
    for (int j = 0; j < k; ++j) e[j] = n01(rng);
    const V x = m1 + l * e;
    const double logp = -0.5 * e.squaredNorm() - 0.5 * logdet1;
    const double logq = -0.5 * ((x - m2).array().square() / var2.array()).sum() - ls2.sum();
    sum += logp - logq;
  }
  EXPECT_NEAR(kl, sum / ns, 0.03) << "closed form " << kl;
  EXPECT_GT(kl, 0.1);
}

TEST(FullKl, GradientCheck) {
  std::mt19937 rng(3);
  const int k = 5;
  V u = randv(k, rng, 0.4), v = randv(k, rng, 0.4);
  M a = low_rank_a<double>(u, v);
  V d = randv(k, rng, 0.3).array().exp().matrix();
  V m1 = randv(k, rng), m2 = randv(k, rng), ls2 = randv(k, rng, 0.3);
  const double eta = 1e-3;
  FullKlGrad<double> g;
  full_kl<double>(m1, a, d, eta, m2, ls2, &g);
  auto f = [&] { return full_kl<double>(m1, a, d, eta, m2, ls2, nullptr); };
  auto check = [&](double* p, Eigen::Index size, const double* analytic, const char* what) {
    for (Eigen::Index i = 0; i < size; ++i) {
      const double keep = p[i], h = 1e-6;
      p[i] = keep + h;
      const double fp = f();
      p[i] = keep - h;
      const double fm = f();
      p[i] = keep;
      const double num = (fp - fm) / (2 * h);
      EXPECT_NEAR(analytic[i], num, 1e-6 * std::max(1.0, std::abs(num))) << what << "[" << i << "]";
    }
  };
  check(m1.data(), k, g.m1.data(), "m1");
  check(a.data(), k * k, g.a.data(), "A");
  check(d.data(), k, g.d.data(), "d");
  check(m2.data(), k, g.m2.data(), "m2");
  check(ls2.data(), k, g.log_s2.data(), "log_s2");
}

TEST(FullKl, NotPositiveDefiniteIsNaN) {
  V m(2), d(2), ls(2);
  m << 0, 0;
  d << 1, 1;
  ls << 0, 0;
  V u(2), v(2);
  u << 1, 0;
  v << -1, 0;  // A = diag(0, 1): singular, S1 singular with eta = 0
  EXPECT_TRUE(std::isnan(full_kl<double>(m, low_rank_a<double>(u, v), d, 0.0, m, ls, nullptr)));
}

}  // namespace
}  // namespace lane::embedder
