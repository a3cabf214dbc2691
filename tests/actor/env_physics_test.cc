// The Bullet multibody built from the URDF agrees with the Eigen model (gravity compensation
// holds the arm), the controller tracks a target pose within the step budget, joint limits
// hold under random actions, bad input gives clear errors and clamped actions are counted.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "actor/env.h"
#include "actor/policies.h"
#include "actor/sim_world.h"
#include "actor/step_response.h"
#include "actor/tasks.h"
#include "controller/osc_controller.h"
#include "controller/robot_paths.h"

namespace lane {
namespace {

EnvConfig state_cfg(const std::string& task) {
  EnvConfig c;
  c.task = task;
  c.render = false;
  return c;
}

TEST(SimWorld, ModelGravityHoldsTheBulletArm) {
  const RobotModel model = RobotModel::load_file(default_robot_urdf());
  SimWorld w(model, 1.0 / 500);
  const Vec7 q0 = OscParams().posture;
  w.set_robot(q0, 0.02);
  std::vector<Eigen::Isometry3d> f;
  for (int k = 0; k < 500; ++k) {  // 1 s
    const ArmState s = w.arm_state();
    model.forward(s.q, s.fingers, &f);
    // Fingers held at 2 cm by a stiff spring.
    w.step(model.gravity(f), 500.0 * (Eigen::Vector2d(0.02, 0.02) - s.fingers));
  }
  // A frame or inertial mapped wrongly into the multibody drifts by tenths of a radian.
  const ArmState s = w.arm_state();
  EXPECT_LT((s.q - q0).cwiseAbs().maxCoeff(), 5e-4) << (s.q - q0).transpose();
  // ...and without compensation the arm falls.
  SimWorld w2(model, 1.0 / 500);
  w2.set_robot(q0, 0.02);
  for (int k = 0; k < 250; ++k) w2.step(Vec7::Zero(), Eigen::Vector2d::Zero());
  EXPECT_GT((w2.arm_state().q - q0).cwiseAbs().maxCoeff(), 0.05);
}

// Proportional actions toward a pose 12 cm and 0.4 rad away; the tool must settle within the
// reach task's 30-step budget.
TEST(Controller, TracksTargetPoseWithinStepBudget) {
  auto env = make_env(state_cfg("reach"));
  env->reset(3);
  Eigen::Isometry3d target = env->true_state().tool;
  target.translation() += Eigen::Vector3d(0.06, -0.08, -0.06);
  target.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()) * target.linear();
  double pos_err = 1, rot_err = 1;
  for (int k = 0; k < env->max_steps(); ++k) {
    const TaskState& s = env->true_state();
    const Eigen::Vector3d dp = (target.translation() - s.tool.translation()) / 0.05;
    const Eigen::Vector3d dr = rotation_error(target.linear(), s.tool.linear()) / 0.5;
    Action a{};
    for (int i = 0; i < 3; ++i) {
      a[i] = static_cast<float>(std::clamp(1.5 * dp[i], -1.0, 1.0));
      a[3 + i] = static_cast<float>(std::clamp(1.5 * dr[i], -1.0, 1.0));
    }
    env->step(a);
  }
  const TaskState& s = env->true_state();
  pos_err = (target.translation() - s.tool.translation()).norm();
  rot_err = rotation_error(target.linear(), s.tool.linear()).norm();
  EXPECT_LT(pos_err, 0.01);
  EXPECT_LT(rot_err, 0.05);
}

TEST(Controller, OneStepMovesAtMostTheActionLimit) {
  auto env = make_env(state_cfg("reach"));
  env->reset(1);
  for (int k = 0; k < 10; ++k) {
    const Eigen::Vector3d p0 = env->true_state().tool.translation();
    env->step(Action{1, 1, -1, 0, 0, 0, -1});
    const Eigen::Vector3d d = env->true_state().tool.translation() - p0;
    EXPECT_LT(d.cwiseAbs().maxCoeff(), 0.05 + 0.01) << "step " << k;
  }
}

TEST(Controller, JointLimitsHoldUnderRandomActions) {
  const RobotModel model = RobotModel::load_file(default_robot_urdf());
  auto env = make_env(state_cfg("lift"));
  auto pol = make_env_policy("random", "lift");
  const double tol = 0.02;  // rad: constraint softness
  for (uint64_t seed = 0; seed < 4; ++seed) {
    pol->reset(seed);
    Observation o = env->reset(seed);
    for (int k = 0; k < env->max_steps(); ++k) {
      auto r = env->step(pol->act(*env, o));
      const Vec7 q = env->true_state().q;
      ASSERT_TRUE(q.allFinite());
      EXPECT_TRUE((q.array() >= model.lower().array() - tol).all()) << q.transpose();
      EXPECT_TRUE((q.array() <= model.upper().array() + tol).all()) << q.transpose();
      EXPECT_LE(env->true_state().gripper_width, 0.08 + 1e-3);
      EXPECT_GE(env->true_state().gripper_width, -1e-3);
      if (r.terminal || r.truncated) break;
    }
  }
}

TEST(Env, NanAndOutOfRangeActionsAreClampedAndCounted) {
  auto env = make_env(state_cfg("lift"));
  env->reset(0);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  StepResult r = env->step(Action{nan, 5.f, -7.f, 0, 0, nan, 0.5f});
  EXPECT_EQ(r.clamped, 4);
  r = env->step(Action{0, 0, 0, 0, 0, 0, 0});
  EXPECT_EQ(r.clamped, 0);
  EXPECT_EQ(env->stats().clamped_actions, 1);
  EXPECT_EQ(env->stats().clamped_values, 4);
  EXPECT_TRUE(env->true_state().tool.matrix().allFinite());
  ASSERT_EQ(r.obs.proprio.size(), 8u);
  for (float x : r.obs.proprio) EXPECT_TRUE(std::isfinite(x));
}

// env.proprio selects the vector: prev_action is the last sanitized action (zeros after reset);
// pose+prev_action is the pose followed by it.
TEST(Env, ProprioModes) {
  EnvConfig c = state_cfg("reach");
  c.proprio = "pose";
  auto pose_env = make_env(c);
  c.proprio = "pose+prev_action";
  auto both_env = make_env(c);
  c.proprio = "prev_action";
  auto prev_env = make_env(c);
  c.proprio = "none";
  EXPECT_EQ(make_env(c)->proprio_dim(), 0);
  EXPECT_EQ(pose_env->proprio_dim(), 8);
  EXPECT_EQ(prev_env->proprio_dim(), 7);
  EXPECT_EQ(both_env->proprio_dim(), 15);
  const Observation o0 = prev_env->reset(3);
  both_env->reset(3);
  pose_env->reset(3);
  EXPECT_EQ(o0.proprio, std::vector<float>(7, 0.f));
  const Action a{0.5f, -0.25f, 2.f, 0, 0, 0.1f, -1.f};  // 2 is clamped to 1
  const std::vector<float> applied{0.5f, -0.25f, 1.f, 0, 0, 0.1f, -1.f};
  EXPECT_EQ(prev_env->step(a).obs.proprio, applied);
  const std::vector<float> both = both_env->step(a).obs.proprio;
  const std::vector<float> pose = pose_env->step(a).obs.proprio;
  ASSERT_EQ(both.size(), 15u);
  EXPECT_EQ(std::vector<float>(both.begin(), both.begin() + 8), pose);
  EXPECT_EQ(std::vector<float>(both.begin() + 8, both.end()), applied);
  EXPECT_EQ(prev_env->reset(4).proprio, std::vector<float>(7, 0.f));
}

// The compliant controller at the 20 Hz policy rate (kp 150, 40 N force clamp) reaches well under
// a fifth of a single commanded displacement within that step and keeps moving after it; at 5 Hz
// it covers more than half within the step and little comes after (the reach config runs at 5 Hz).
TEST(Env, StepResponseSettlesAtFiveHertz) {
  EnvConfig c = state_cfg("reach");
  c.policy_hz = 20;
  for (const AxisResponse& r : measure_step_response(c)) {
    EXPECT_LT(r.own_step, 0.2) << "axis " << r.axis << " sign " << r.sign;
    if (r.axis > 0) {
      EXPECT_GT(r.total, 1.5 * r.own_step) << "axis " << r.axis;  // still moving
    }
  }
  c.policy_hz = 5;
  for (const AxisResponse& r : measure_step_response(c)) {
    EXPECT_GT(r.own_step, 0.5) << "axis " << r.axis << " sign " << r.sign;
    EXPECT_LT(std::abs(r.total - r.own_step), 0.1) << "axis " << r.axis << " sign " << r.sign;
  }
  // A small correction is followed in proportion (no dead band): a 0.1 and a 0.4 command reach
  // the same fraction of what they ask for, within 0.05.
  const auto small = measure_step_response(c, 0, 5, 0.1f);
  const auto mid = measure_step_response(c, 0, 5, 0.4f);
  ASSERT_EQ(small.size(), mid.size());
  for (size_t i = 0; i < small.size(); ++i) {
    EXPECT_GT(small[i].total, 0.5) << "axis " << small[i].axis;
    EXPECT_NEAR(small[i].total, mid[i].total, 0.05) << "axis " << small[i].axis;
  }
}

// The orientation workspace (env.max_turn): 30 steps of full rotation commands turn the tool
// far from home without it, and not past the limit (+ the controller's small overshoot) with it.
TEST(Env, MaxTurnBoundsTheToolOrientation) {
  auto turned = [](double max_turn) {
    EnvConfig c = state_cfg("reach");
    c.policy_hz = 5;
    c.max_rotation = 0.1;
    c.max_turn = max_turn;
    auto env = make_env(c);
    env->reset(3);
    const Eigen::Quaterniond q0(env->true_state().tool.rotation());
    double worst = 0;
    for (int k = 0; k < 30; ++k) {
      env->step(Action{0, 0, 0, 1, 1, 1, 0});
      worst = std::max(worst, q0.angularDistance(Eigen::Quaterniond(env->true_state().tool.rotation())));
    }
    return worst;
  };
  EXPECT_GT(turned(3.2), 1.0);
  EXPECT_LT(turned(0.35), 0.35 + 0.08);
}

TEST(Env, BadConfigIsAClearError) {
  try {
    make_env(state_cfg("juggle"));
    FAIL() << "expected EnvError";
  } catch (const EnvError& e) {
    EXPECT_NE(std::string(e.what()).find("juggle"), std::string::npos);
  }
  EnvConfig c = state_cfg("lift");
  c.robot_urdf = "/nonexistent.urdf";
  EXPECT_THROW(make_env(c), EnvError);
  auto env = make_env(state_cfg("lift"));
  EXPECT_THROW(env->step(Action{}), EnvError);  // before reset
}

TEST(Env, SparseRewardAndTimeLimit) {
  EnvConfig c = state_cfg("lift");
  c.r_live = -1;
  c.r_done = 100;
  auto env = make_env(c);
  env->reset(0);
  StepResult r;
  for (int k = 0; k < env->max_steps(); ++k) {
    r = env->step(Action{});
    if (k + 1 < env->max_steps()) {
      EXPECT_FALSE(r.truncated);
      EXPECT_EQ(r.reward, -1.f);
    }
  }
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminal);
  EXPECT_EQ(env->max_steps(), 40);
}

}  // namespace
}  // namespace lane
