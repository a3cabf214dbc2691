// Epsilon (Eq. 11), nearest demo (Eq. 12) and bonus (Eq. 13) on hand-made latents.
#include <gtest/gtest.h>

#include <cmath>

#include "embedder/relabel.h"

namespace lane::embedder {
namespace {

// Two 1-D... 2-D demos: demo 0 along x at (0,0),(1,0),(2,0) (T=2); demo 1 at (0,3),(0,5) (T=1).
DemoLatents hand_demos() {
  DemoLatents d;
  d.z.resize(2, 5);
  d.z << 0, 1, 2, 0, 0,  //
      0, 0, 0, 3, 5;
  d.demo = {0, 0, 0, 1, 1};
  d.t = {0, 1, 2, 0, 1};
  d.length = {2, 1};
  return d;
}

TEST(Relabel, EpsilonIsMeanConsecutiveDistance) {
  // Pairs: 1, 1 (demo 0), 2 (demo 1); (2,0)-(0,3) is not consecutive. Mean 4/3.
  EXPECT_NEAR(compute_epsilon(hand_demos()), 4.0 / 3.0, 1e-6);
  DemoLatents none;
  EXPECT_EQ(compute_epsilon(none), 0.0);
}

TEST(Relabel, NearestDemo) {
  const DemoLatents d = hand_demos();
  nn::Matf q(2, 3);
  q << 1.9f, 0.1f, 10,  //
      0.2f, 4.1f, 0;
  std::vector<Nearest> n;
  nearest_demos(d, q, n);
  ASSERT_EQ(n.size(), 3u);
  EXPECT_EQ(n[0].demo, 0);
  EXPECT_EQ(n[0].t, 2);
  EXPECT_NEAR(n[0].dist, std::sqrt(0.01 + 0.04), 1e-6);
  EXPECT_EQ(n[1].demo, 1);
  EXPECT_EQ(n[1].t, 1);  // (0,5) at 0.9+... : |(0.1,-0.9)| = 0.906 < |(0.1,1.1)|
  EXPECT_NEAR(n[1].dist, std::sqrt(0.01 + 0.81), 1e-6);
  EXPECT_EQ(n[2].demo, 0);
  EXPECT_EQ(n[2].t, 2);
  EXPECT_NEAR(n[2].dist, 8.0, 1e-5);
}

// alpha 0.5, r_e 0.8: bonuses of hand_demos() that are easy to check by hand.
BonusParams hand_params() {
  BonusParams p;
  p.alpha = 0.5;
  p.r_e = 0.8;
  return p;
}

TEST(Relabel, BonusFormula) {
  const DemoLatents d = hand_demos();
  const double eps = 4.0 / 3.0;
  BonusParams p = hand_params();
  Nearest n0{0, 0, 0, 0.5f};  // demo 0, t = 0: T - t = 2 -> 0.5^2 * 0.8
  EXPECT_NEAR(bonus_of(n0, d, eps, false, p), 0.2, 1e-7);
  Nearest n2{2, 0, 2, 1.0f};  // at the demo's goal step: alpha^0 r_e
  EXPECT_NEAR(bonus_of(n2, d, eps, false, p), 0.8, 1e-7);
  Nearest n3{3, 1, 0, 1.3f};  // demo 1, T = 1, t = 0
  EXPECT_NEAR(bonus_of(n3, d, eps, false, p), 0.4, 1e-7);
  // Beyond epsilon: 0. At the goal: 0. No demo: 0.
  Nearest far{0, 0, 0, 1.34f};
  EXPECT_EQ(bonus_of(far, d, eps, false, p), 0.0f);
  EXPECT_EQ(bonus_of(n2, d, eps, true, p), 0.0f);
  EXPECT_EQ(bonus_of(Nearest{}, d, eps, false, p), 0.0f);
  // alpha = 1 ablation: r_e wherever within epsilon.
  p.alpha = 1;
  EXPECT_NEAR(bonus_of(n0, d, eps, false, p), 0.8, 1e-7);
  // L2-inverse ablation: r_e * min(1, eps / d).
  p.kind = BonusKind::kL2Inverse;
  EXPECT_NEAR(bonus_of(Nearest{0, 0, 0, 1.0f}, d, eps, false, p), 0.8, 1e-7);
  EXPECT_NEAR(bonus_of(Nearest{0, 0, 0, 2.0f}, d, eps, false, p), 0.8 * eps / 2.0, 1e-6);  // no gate
  p.kind = BonusKind::kNone;
  EXPECT_EQ(bonus_of(n2, d, eps, false, p), 0.0f);
}

TEST(Relabel, BonusRadiusScalesEpsilon) {
  const DemoLatents d = hand_demos();
  const double eps = 4.0 / 3.0;
  BonusParams p = hand_params();
  p.epsilon_scale = 2;  // radius 8/3
  Nearest n{0, 0, 0, 2.6f};  // beyond epsilon, inside 2 epsilon: demo 0, t = 0 -> 0.5^2 * 0.8
  EXPECT_NEAR(bonus_of(n, d, eps, false, p), 0.2, 1e-7);
  n.dist = 2.7f;  // beyond 2 epsilon
  EXPECT_EQ(bonus_of(n, d, eps, false, p), 0.0f);
  p.kind = BonusKind::kL2Inverse;  // min(1, radius / d)
  EXPECT_NEAR(bonus_of(Nearest{0, 0, 0, 4.0f}, d, eps, false, p), 0.8 * (8.0 / 3.0) / 4.0, 1e-6);
}

TEST(Relabel, NearestMatchesBruteForceOnManyPoints) {
  std::mt19937 rng(2);
  std::normal_distribution<float> n01;
  DemoLatents d;
  const int nd = 57, nq = 5000, k = 16;
  d.z.resize(k, nd);
  for (int j = 0; j < nd; ++j) {
    d.demo.push_back(j / 19);
    d.t.push_back(j % 19);
    for (int i = 0; i < k; ++i) d.z(i, j) = n01(rng);
  }
  d.length = {18, 18, 18};
  nn::Matf q(k, nq);
  for (Eigen::Index i = 0; i < q.size(); ++i) q.data()[i] = n01(rng);
  std::vector<Nearest> out;
  nearest_demos(d, q, out);
  int agree = 0;
  for (int i = 0; i < nq; ++i) {
    Eigen::Index best;
    (d.z.colwise() - q.col(i)).colwise().squaredNorm().minCoeff(&best);
    agree += out[size_t(i)].column == int(best);
  }
  EXPECT_EQ(agree, nq);
}

}  // namespace
}  // namespace lane::embedder
