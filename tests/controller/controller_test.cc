// Controller pieces on hand-made numbers: action sanitizing and mapping limits, the torque
// clamp, the Cartesian force clamp, joint-limit counter-torque, IK, demonstrator errors.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "controller/action_map.h"
#include "controller/demonstrator.h"
#include "controller/ik.h"
#include "controller/osc_controller.h"
#include "controller/robot_paths.h"

namespace lane {
namespace {

const RobotModel& model() {
  static const RobotModel m = RobotModel::load_file(default_robot_urdf());
  return m;
}

TEST(ActionMap, SanitizeCountsNanAndOutOfRange) {
  Action a = {0.5f, std::numeric_limits<float>::quiet_NaN(), 3.f, -2.f,
              std::numeric_limits<float>::infinity(), -1.f, 1.f};
  EXPECT_EQ(sanitize_action(&a), 4);
  EXPECT_EQ(a[0], 0.5f);
  EXPECT_EQ(a[1], 0.f);
  EXPECT_EQ(a[2], 1.f);
  EXPECT_EQ(a[3], -1.f);
  EXPECT_EQ(a[4], 0.f);
  EXPECT_EQ(a[5], -1.f);
  EXPECT_EQ(a[6], 1.f);
}

TEST(ActionMap, DeltasRespectLimits) {
  ActionLimits lim;
  const Eigen::Isometry3d tool = model().tcp_pose(OscParams().posture);
  const Action full = {1, -1, 1, 1, -1, 1, 0};
  const Eigen::Isometry3d t = target_from_action(tool, full, lim);
  const Eigen::Vector3d d = t.translation() - tool.translation();
  EXPECT_NEAR(d.cwiseAbs().maxCoeff(), 0.05, 1e-12);
  const Eigen::Vector3d r = rotation_error(t.linear(), tool.linear());
  EXPECT_NEAR(r.cwiseAbs().maxCoeff(), 0.5, 1e-9);
  EXPECT_NEAR(gripper_width_from_action(-1, lim), 0.08, 1e-12);
  EXPECT_NEAR(gripper_width_from_action(1, lim), 0.0, 1e-12);
}

TEST(ActionMap, LimitTurnKeepsTheTargetWithinTheOrientationWorkspace) {
  const Eigen::Matrix3d home = model().tcp_pose(OscParams().posture).linear();
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, -0.5).normalized();
  const Eigen::Matrix3d far = Eigen::AngleAxisd(1.0, axis).toRotationMatrix() * home;
  const Eigen::Matrix3d near = Eigen::AngleAxisd(0.2, axis).toRotationMatrix() * home;
  // Within the limit: unchanged. Beyond: 0.3 rad from home, on the same arc (world axis kept).
  EXPECT_TRUE(limit_turn(near, home, 0.3).isApprox(near, 1e-12));
  const Eigen::Matrix3d lim = limit_turn(far, home, 0.3);
  const Eigen::AngleAxisd rel(lim * home.transpose());
  EXPECT_NEAR(rel.angle(), 0.3, 1e-9);
  EXPECT_NEAR(rel.axis().dot(axis), 1.0, 1e-9);
  EXPECT_TRUE(limit_turn(far, home, 3.2).isApprox(far, 1e-12));  // >= pi: no limit
}

TEST(Osc, TorquesWithinEffortAndForceClamped) {
  OscParams p;
  OscController osc(model(), p);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0, 1);
  for (int trial = 0; trial < 50; ++trial) {
    ArmState s;
    s.q = p.posture;
    for (int i = 0; i < kArmDof; ++i) {
      s.q[i] += 0.3 * n(rng);
      s.qd[i] = 0.5 * n(rng);
    }
    s.q = s.q.cwiseMax(model().lower()).cwiseMin(model().upper());
    Eigen::Isometry3d target = model().tcp_pose(s.q);
    target.translation() += Eigen::Vector3d(n(rng), n(rng), n(rng));  // far away: clamps
    OscDebug dbg;
    const Vec7 tau = osc.torque(s, target, &dbg);
    for (int i = 0; i < kArmDof; ++i) EXPECT_LE(std::abs(tau[i]), model().effort()[i] + 1e-9);
    EXPECT_LE(dbg.wrench.head<3>().norm(), p.max_force + 1e-9);
    EXPECT_LE(dbg.wrench.tail<3>().norm(), p.max_moment + 1e-9);
    EXPECT_TRUE(dbg.force_clamped);
  }
}

TEST(Osc, AtEquilibriumOnlyGravityAndPosture) {
  OscParams p;
  OscController osc(model(), p);
  ArmState s;
  s.q = p.posture;
  std::vector<Eigen::Isometry3d> f;
  model().forward(s.q, s.fingers, &f);
  const Vec7 tau = osc.torque(s, f[model().tcp_link()]);
  EXPECT_LT((tau - model().gravity(f)).norm(), 1e-6);
}

TEST(Osc, CounterTorqueNearJointLimits) {
  Vec7 q = OscParams().posture;
  EXPECT_LT(joint_limit_torque(model(), q, 0.12, 0.3).norm(), 1e-12);
  q[0] = model().lower()[0] + 0.02;  // inside the lower margin: push up
  q[5] = model().upper()[5] - 0.01;  // inside the upper margin: push down
  const Vec7 t = joint_limit_torque(model(), q, 0.12, 0.3);
  EXPECT_GT(t[0], 0);
  EXPECT_LT(t[5], 0);
  EXPECT_LE(std::abs(t[0]), 0.3 * model().effort()[0] + 1e-9);
  EXPECT_EQ(t[1], 0);
}

TEST(Ik, ReachesAPoseDown) {
  Eigen::Isometry3d target = Eigen::Isometry3d::Identity();
  target.translation() = Eigen::Vector3d(0.5, 0.05, 0.15);
  target.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  Vec7 q;
  ASSERT_TRUE(solve_ik(model(), target, OscParams().posture, &q));
  EXPECT_LT((model().tcp_pose(q).translation() - target.translation()).norm(), 1e-3);
  EXPECT_TRUE((q.array() >= model().lower().array()).all());
  EXPECT_TRUE((q.array() <= model().upper().array()).all());
}

TEST(Demonstrator, UnknownTaskThrows) {
  EXPECT_THROW(make_demonstrator("juggle"), std::invalid_argument);
  EXPECT_NE(make_demonstrator("lift"), nullptr);
}

}  // namespace
}  // namespace lane
