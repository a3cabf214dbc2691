// Robot model from the shipped URDF: published Panda kinematics, Jacobian and gravity checked
// against finite differences, mass matrix properties, clear errors for bad URDFs.
#include <gtest/gtest.h>

#include <random>

#include "controller/robot_model.h"
#include "controller/robot_paths.h"
#include "controller/osc_controller.h"

namespace lane {
namespace {

const RobotModel& model() {
  static const RobotModel m = RobotModel::load_file(default_robot_urdf());
  return m;
}

Vec7 random_q(std::mt19937_64& rng) {
  Vec7 q;
  for (int i = 0; i < kArmDof; ++i) {
    std::uniform_real_distribution<double> u(model().lower()[i] + 0.1, model().upper()[i] - 0.1);
    q[i] = u(rng);
  }
  return q;
}

TEST(RobotModel, LoadsPublishedLimits) {
  const RobotModel& m = model();
  EXPECT_NEAR(m.lower()[3], -3.0718, 1e-9);
  EXPECT_NEAR(m.upper()[3], -0.0698, 1e-9);
  EXPECT_NEAR(m.upper()[5], 3.7525, 1e-9);
  EXPECT_NEAR(m.effort()[0], 87, 1e-9);
  EXPECT_NEAR(m.effort()[6], 12, 1e-9);
  EXPECT_NEAR(m.finger_max(), 0.04, 1e-12);  // 0-8 cm gripper
}

TEST(RobotModel, ZeroPoseMatchesModifiedDh) {
  // At q = 0 the Panda flange is at (a7, 0, d1 + d3 + d5 - dF) pointing down; tcp 0.1034 below.
  const Eigen::Isometry3d t = model().tcp_pose(Vec7::Zero());
  EXPECT_NEAR(t.translation().x(), 0.088, 1e-9);
  EXPECT_NEAR(t.translation().y(), 0.0, 1e-9);
  EXPECT_NEAR(t.translation().z(), 0.333 + 0.316 + 0.384 - 0.107 - 0.1034, 1e-9);
  EXPECT_NEAR((t.linear() * Eigen::Vector3d::UnitZ()).z(), -1.0, 1e-9);
}

TEST(RobotModel, JacobianMatchesFiniteDifferences) {
  std::mt19937_64 rng(7);
  std::vector<Eigen::Isometry3d> f;
  for (int trial = 0; trial < 10; ++trial) {
    const Vec7 q = random_q(rng);
    model().forward(q, Eigen::Vector2d(0.02, 0.02), &f);
    const Eigen::Isometry3d t0 = f[model().tcp_link()];
    const Jac6x7 j = model().jacobian(f, model().tcp_link(), t0.translation());
    const double h = 1e-6;
    for (int i = 0; i < kArmDof; ++i) {
      Vec7 qh = q;
      qh[i] += h;
      const Eigen::Isometry3d t1 = model().tcp_pose(qh, 0.02);
      const Eigen::Vector3d dv = (t1.translation() - t0.translation()) / h;
      const Eigen::Vector3d dw = rotation_error(t1.linear(), t0.linear()) / h;
      EXPECT_LT((dv - j.block<3, 1>(0, i)).norm(), 1e-5) << "trial " << trial << " joint " << i;
      EXPECT_LT((dw - j.block<3, 1>(3, i)).norm(), 1e-5) << "trial " << trial << " joint " << i;
    }
  }
}

double potential(const Vec7& q) {
  std::vector<Eigen::Isometry3d> f;
  model().forward(q, Eigen::Vector2d(0.02, 0.02), &f);
  double v = 0;
  for (size_t i = 0; i < f.size(); ++i) {
    const auto& l = model().links()[i];
    v += l.mass * 9.81 * (f[i] * l.com).z();
  }
  return v;
}

TEST(RobotModel, GravityIsGradientOfPotential) {
  std::mt19937_64 rng(11);
  std::vector<Eigen::Isometry3d> f;
  for (int trial = 0; trial < 5; ++trial) {
    const Vec7 q = random_q(rng);
    model().forward(q, Eigen::Vector2d(0.02, 0.02), &f);
    const Vec7 g = model().gravity(f);
    for (int i = 0; i < kArmDof; ++i) {
      Vec7 a = q, b = q;
      a[i] += 1e-6;
      b[i] -= 1e-6;
      EXPECT_NEAR(g[i], (potential(a) - potential(b)) / 2e-6, 1e-4) << "joint " << i;
    }
  }
}

TEST(RobotModel, MassMatrixSymmetricPositiveDefinite) {
  std::mt19937_64 rng(3);
  std::vector<Eigen::Isometry3d> f;
  for (int trial = 0; trial < 5; ++trial) {
    model().forward(random_q(rng), Eigen::Vector2d::Zero(), &f);
    const Mat7 m = model().mass_matrix(f);
    EXPECT_LT((m - m.transpose()).norm(), 1e-12);
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<Mat7>(m).eigenvalues().minCoeff(), 1e-4);
  }
}

TEST(RobotModel, BadUrdfIsAClearError) {
  EXPECT_THROW(RobotModel::load_string("<robot name='x'><link"), RobotModelError);
  EXPECT_THROW(RobotModel::load_file("/nonexistent/robot.urdf"), RobotModelError);
  // Parses, but is not a 7-DoF arm with a gripper.
  const std::string one_joint =
      "<robot name='r'><link name='a'/><link name='panda_tcp'/>"
      "<joint name='j' type='revolute'><parent link='a'/><child link='panda_tcp'/>"
      "<axis xyz='0 0 1'/><limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>";
  try {
    RobotModel::load_string(one_joint);
    FAIL() << "expected RobotModelError";
  } catch (const RobotModelError& e) {
    EXPECT_NE(std::string(e.what()).find("7 revolute"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace lane
