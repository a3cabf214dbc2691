// The E2C baseline's pieces on a transition set by hand: the locally linear mean prediction
// A z + B a + c, the quadratic cost toward the goal latent, and MPPI planning toward it.
#include <gtest/gtest.h>

#include <random>

#include "core/mppi.h"
#include "embedder/e2c.h"

namespace lane::embedder {
namespace {

using Vecf = nn::Vec<float>;

// A model whose transition M(z) is constant: its last layer's weights zero and its bias
// [u; v; B (column-major); c].
EmbedModel<float> constant_transition(const Vecf& u, const Vecf& v, const nn::Matf& b, const Vecf& c) {
  ModelSpec s;
  s.feature_dim = 3, s.latent_dim = 2, s.action_dim = 2, s.hidden = {8};
  std::mt19937 rng(1);
  EmbedModel<float> m(s, rng);
  auto ps = m.params();
  nn::Param<float>& w = *ps[ps.size() - 2];
  nn::Param<float>& bias = *ps[ps.size() - 1];
  EXPECT_EQ(bias.value.rows(), 2 * 2 + 2 * 2 + 2);
  w.value.setZero();
  bias.value << u, v, Eigen::Map<const Vecf>(b.data(), 4), c;
  return m;
}

TEST(E2c, MeanPredictionIsAzPlusBaPlusC) {
  // A = I + u v^T = [[1, 1], [0, 1]], B = 0.1 I, c = (0.5, -0.5); z = (1, 2), a = (1, -1):
  // A z = (3, 2), B a = (0.1, -0.1), so z' = (3.6, 1.4).
  const nn::Matf b = 0.1f * nn::Matf::Identity(2, 2);
  Vecf c(2);
  c << 0.5f, -0.5f;
  const EmbedModel<float> m = constant_transition(Vecf::Unit(2, 0), Vecf::Unit(2, 1), b, c);
  nn::Matf z(2, 1), a(2, 1), z2;
  z << 1, 2;
  a << 1, -1;
  EmbedModel<float>::EncodeWorkspace ws;
  m.predict_mean(z, a, z2, ws);
  EXPECT_NEAR(z2(0, 0), 3.6f, 1e-6f);
  EXPECT_NEAR(z2(1, 0), 1.4f, 1e-6f);
  // The planner's reward: -||z' - goal||^2 = -((3.6 - 3)^2 + (1.4 - 1)^2) = -0.52.
  nn::Matf goal(2, 1);
  goal << 3, 1;
  E2cPlanningModel e2c(m, goal);
  nn::Matf zn, r;
  e2c.step(z, a, zn, r);
  EXPECT_NEAR(r(0, 0), -0.52f, 1e-5f);
  nn::Matf v;
  e2c.terminal_value(z, v);
  EXPECT_EQ(v.cols(), 1);
  EXPECT_EQ(v(0, 0), 0.f);
  std::mt19937 rng(1);
  EXPECT_FALSE(e2c.policy(z, 0.1f, rng, a));
  EXPECT_THROW(E2cPlanningModel(m, nn::Matf::Zero(3, 1)), nn::ShapeError);
}

TEST(E2c, PlansTowardTheGoalLatent) {
  // z' = z + 0.1 a: from z0 = 0 to the goal (0.05, -0.05) the best first action is (0.5, -0.5).
  const EmbedModel<float> m = constant_transition(Vecf::Zero(2), Vecf::Zero(2), 0.1f * nn::Matf::Identity(2, 2),
                                                  Vecf::Zero(2));
  nn::Matf goal(2, 1);
  goal << 0.05f, -0.05f;
  E2cPlanningModel e2c(m, goal);
  MppiOptions o;
  o.horizon = 1, o.samples = 1024, o.elites = 64, o.iterations = 8, o.policy_fraction = 0, o.temperature = 50;
  MppiPlanner planner(2, o);
  std::mt19937 rng(3);
  float action[2];
  planner.plan(e2c, nn::Matf::Zero(2, 1), 1, 0.01f, false, true, rng, action);
  EXPECT_NEAR(action[0], 0.5f, 0.1f);
  EXPECT_NEAR(action[1], -0.5f, 0.1f);
}

}  // namespace
}  // namespace lane::embedder
