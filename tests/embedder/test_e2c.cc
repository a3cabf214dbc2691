// The E2C baseline's pieces on a transition set by hand: the locally linear mean prediction
// A z + B a + c, the quadratic cost toward the goal latent, and MPPI planning toward it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "core/policy/mppi.h"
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

// The goal latent is the mean of each demo's last state: demo 0 ends at (1, 3) (t 2), demo 1 at
// (3, 5) (t 1, listed before its t 0): goal (2, 4).
TEST(E2c, GoalLatentIsTheMeanOfTheDemosLastStates) {
  DemoLatents d;
  d.z.resize(2, 5);
  d.z << 0, 9, 1, 3, 7,
         0, 9, 3, 5, 7;
  d.demo = {0, 0, 0, 1, 1};
  d.t = {0, 1, 2, 1, 0};
  d.length = {2, 1};
  const nn::Matf g = demo_goal_latent(d);
  EXPECT_FLOAT_EQ(g(0, 0), 2.f);
  EXPECT_FLOAT_EQ(g(1, 0), 4.f);
  EXPECT_THROW(demo_goal_latent(DemoLatents{}), std::invalid_argument);
}

// The LNE2 payload carries the model, its features and the goal: the policy it decodes to
// encodes an observation as the model does, and plans toward the goal as the planner does on
// that latent (the same seed, the same action); with z' = z + 0.1 a and the goal 0.05 (1, -1)
// from the observation's latent, the first action is about (0.5, -0.5).
TEST(E2c, PayloadRoundTripAndPolicyPlansTowardTheGoal) {
  EmbedModel<float> m = constant_transition(Vecf::Zero(2), Vecf::Zero(2), 0.1f * nn::Matf::Identity(2, 2),
                                            Vecf::Zero(2));
  FeatureSpec f;
  f.kind = "state", f.state_dim = 3, f.cameras = 0;
  const float w[3] = {0.3f, -0.2f, 0.9f};
  nn::Matf z0;
  EmbedModel<float>::EncodeWorkspace ws;
  m.encode_mean(nn::CMap<float>(w, 3, 1), z0, ws);
  nn::Matf goal = z0;
  goal(0, 0) += 0.05f, goal(1, 0) -= 0.05f;
  const std::vector<uint8_t> bytes = encode_e2c_model(m, f, goal);
  ASSERT_TRUE(is_e2c_model(bytes));
  MppiOptions o;
  o.horizon = 1, o.samples = 1024, o.elites = 64, o.iterations = 8, o.policy_fraction = 0, o.temperature = 50;
  E2cPolicy p = E2cPolicy::from_bytes(bytes, o);
  EXPECT_EQ(p.feature_spec().kind, "state");
  EXPECT_TRUE(p.goal().isApprox(goal));
  ObservationView obs{0, 0, 0, nullptr, w, 3};
  PlanOptions plan;
  plan.horizon = 1, plan.min_std = 0.01f, plan.explore = false;
  std::mt19937 rng(3), rng2(3);
  float a[2], want[2];
  p.act(obs, plan, true, rng, a);
  EXPECT_TRUE(p.latent().isApprox(z0));
  E2cPlanningModel e2c(m, goal);
  MppiPlanner planner(2, o);
  planner.plan(e2c, z0, 1, 0.01f, false, true, rng2, want);
  EXPECT_FLOAT_EQ(a[0], want[0]);
  EXPECT_FLOAT_EQ(a[1], want[1]);
  EXPECT_NEAR(a[0], 0.5f, 0.1f);
  EXPECT_NEAR(a[1], -0.5f, 0.1f);
  // An observation of other sizes is refused by the features.
  ObservationView wrong{0, 0, 0, nullptr, w, 2};
  EXPECT_THROW(p.act(wrong, plan, false, rng, a), FeatureError);
}

// Every received byte may be hostile: truncations at every length, a wrong magic, format
// version or goal size, trailing bytes, a non-finite goal and a spec asking for huge layers are
// each refused with nn::FormatError, never a crash or a huge allocation.
TEST(E2c, DamagedPayloadsAreRefused) {
  EmbedModel<float> m = constant_transition(Vecf::Zero(2), Vecf::Zero(2), nn::Matf::Identity(2, 2), Vecf::Zero(2));
  FeatureSpec f;
  f.kind = "state", f.state_dim = 3, f.cameras = 0;
  const std::vector<uint8_t> good = encode_e2c_model(m, f, nn::Matf::Zero(2, 1));
  const MppiOptions o;
  EXPECT_NO_THROW(E2cPolicy::from_bytes(good, o));
  for (size_t n = 0; n < good.size(); n += (n < 64 ? 1 : 97)) {
    const std::vector<uint8_t> cut(good.begin(), good.begin() + long(n));
    EXPECT_THROW(E2cPolicy::from_bytes(cut, o), nn::FormatError) << "cut at " << n;
  }
  auto damaged = [&](auto change) {
    std::vector<uint8_t> b = good;
    change(b);
    return b;
  };
  EXPECT_THROW(E2cPolicy::from_bytes(damaged([](auto& b) { b[3] = 'X'; }), o), nn::FormatError);
  EXPECT_THROW(E2cPolicy::from_bytes(damaged([](auto& b) { b[4] = 9; }), o), nn::FormatError);
  EXPECT_THROW(E2cPolicy::from_bytes(damaged([](auto& b) { b.push_back(0); }), o), nn::FormatError);
  EXPECT_THROW(E2cPolicy::from_bytes(damaged([](auto& b) {
                 const float nan = std::nanf("");
                 std::memcpy(b.data() + b.size() - 4, &nan, 4);
               }), o),
               nn::FormatError);
  EXPECT_THROW(E2cPolicy::from_bytes(damaged([](auto& b) { b[b.size() - 12] = 3; }), o), nn::FormatError);  // goal dims
  // onnx features naming a file other than the receiver's own embedder.onnx_model: refused before
  // anything opens it.
  FeatureSpec onnx = f;
  onnx.kind = "onnx", onnx.onnx_path = "/etc/shadow", onnx.cameras = 1;
  const std::vector<uint8_t> elsewhere = encode_e2c_model(m, onnx, nn::Matf::Zero(2, 1));
  try {
    E2cPolicy::from_bytes(elsewhere, o, "/models/dinov2.onnx");
    ADD_FAILURE() << "a payload chose the ONNX file to open";
  } catch (const nn::FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("'/etc/shadow', not this host's embedder.onnx_model '/models/dinov2.onnx'"),
              std::string::npos)
        << e.what();
  }
  // A spec asking for 100,000-wide layers: refused before anything is allocated.
  std::vector<uint8_t> huge = good;
  const std::string specs(reinterpret_cast<const char*>(good.data() + 12), good[8] | (good[9] << 8));
  std::string bad = specs;
  const size_t at = bad.find("hidden=");
  ASSERT_NE(at, std::string::npos);
  bad.replace(at, bad.find('\n', at) - at, "hidden=100000");
  huge.erase(huge.begin() + 12, huge.begin() + 12 + long(specs.size()));
  huge.insert(huge.begin() + 12, bad.begin(), bad.end());
  const uint32_t len = uint32_t(bad.size());
  std::memcpy(huge.data() + 8, &len, 4);
  try {
    E2cPolicy::from_bytes(huge, o);
    ADD_FAILURE() << "a 100,000-wide layer was accepted";
  } catch (const nn::FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("hidden width out of range"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace lane::embedder
