// Compliant operational-space controller (LaNE paper 7.8.1, extended Cartesian impedance):
// the tool tracks an equilibrium pose as a critically damped mass-spring-damper in task space
// (Lambda-weighted), the Cartesian force/moment is clamped, a nullspace term holds a posture,
// joints get a counter-torque near their limits, gravity is compensated from the model.
// Coriolis terms are neglected (slow arm). Holds a reference to the model; not thread-safe.
#pragma once

#include "controller/robot_model.h"

namespace lane {

struct OscParams {
  double kp = 150;            // 1/s^2, translational stiffness per unit task-space mass
  double kp_rot = 150;        // 1/s^2, rotational
  double damping_ratio = 1.0; // 1 = critically damped: kd = 2 * zeta * sqrt(kp)
  double kp_null = 10;        // 1/s^2, nullspace posture stiffness
  double max_force = 40;      // N, clamp on the Cartesian force
  double max_moment = 8;      // N m, clamp on the Cartesian moment
  double limit_margin = 0.12; // rad, counter-torque zone next to each joint limit
  double limit_torque = 0.3;  // fraction of the joint's effort limit applied at the limit
  Vec7 posture = (Vec7() << 0, -0.3, 0, -2.2, 0, 2.0, 0.785).finished();
};

struct ArmState {
  Vec7 q = Vec7::Zero();
  Vec7 qd = Vec7::Zero();
  Eigen::Vector2d fingers = Eigen::Vector2d::Zero();  // m, each finger
};

// What one torque computation saw; for tests and logging.
struct OscDebug {
  Eigen::Vector3d position_error = Eigen::Vector3d::Zero();  // m, world
  Eigen::Vector3d rotation_error = Eigen::Vector3d::Zero();  // rad, world rotation vector
  Eigen::Matrix<double, 6, 1> wrench = Eigen::Matrix<double, 6, 1>::Zero();  // after clamp
  bool force_clamped = false;
};

// Rotation vector r with exp(r) * from = to (world frame), |r| <= pi.
Eigen::Vector3d rotation_error(const Eigen::Matrix3d& to, const Eigen::Matrix3d& from);

class OscController {
 public:
  OscController(const RobotModel& model, const OscParams& p) : model_(model), p_(p) {}

  // Arm joint torques (N m) toward `target` (tool pose, world), clamped to the effort limits.
  Vec7 torque(const ArmState& s, const Eigen::Isometry3d& target, OscDebug* debug = nullptr);

  const OscParams& params() const { return p_; }

 private:
  const RobotModel& model_;
  OscParams p_;
  std::vector<Eigen::Isometry3d> frames_;
};

// Counter-torque that pushes joints out of the `margin` zone next to their limits (LaNE 7.8.1).
Vec7 joint_limit_torque(const RobotModel& model, const Vec7& q, double margin, double fraction);

}  // namespace lane
