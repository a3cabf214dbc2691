#include "controller/osc_controller.h"

#include <cmath>

namespace lane {

Eigen::Vector3d rotation_error(const Eigen::Matrix3d& to, const Eigen::Matrix3d& from) {
  const Eigen::AngleAxisd aa(to * from.transpose());
  return aa.axis() * aa.angle();
}

Vec7 joint_limit_torque(const RobotModel& model, const Vec7& q, double margin, double fraction) {
  Vec7 tau = Vec7::Zero();
  for (int i = 0; i < kArmDof; ++i) {
    const double lo = q[i] - model.lower()[i];
    const double hi = model.upper()[i] - q[i];
    const double peak = fraction * model.effort()[i];
    if (lo < margin) tau[i] += peak * std::min(1.0, (margin - lo) / margin);
    if (hi < margin) tau[i] -= peak * std::min(1.0, (margin - hi) / margin);
  }
  return tau;
}

Vec7 OscController::torque(const ArmState& s, const Eigen::Isometry3d& target, OscDebug* debug) {
  model_.forward(s.q, s.fingers, &frames_);
  const Eigen::Isometry3d& tcp = frames_[model_.tcp_link()];
  const Jac6x7 j = model_.jacobian(frames_, model_.tcp_link(), tcp.translation());
  const Mat7 m = model_.mass_matrix(frames_);
  const Eigen::LLT<Mat7> m_llt(m);
  const Eigen::Matrix<double, 7, 6> minv_jt = m_llt.solve(j.transpose());
  Eigen::Matrix<double, 6, 6> lambda_inv = j * minv_jt;
  lambda_inv.diagonal().array() += 1e-6;  // regularise near singular poses
  const Eigen::Matrix<double, 6, 6> lambda = lambda_inv.ldlt().solve(
      Eigen::Matrix<double, 6, 6>::Identity());

  const Eigen::Vector3d e_p = target.translation() - tcp.translation();
  const Eigen::Vector3d e_r = rotation_error(target.linear(), tcp.linear());
  const Eigen::Matrix<double, 6, 1> v = j * s.qd;
  const double kd = 2 * p_.damping_ratio * std::sqrt(p_.kp);
  const double kd_r = 2 * p_.damping_ratio * std::sqrt(p_.kp_rot);
  Eigen::Matrix<double, 6, 1> acc;
  acc.head<3>() = p_.kp * e_p - kd * v.head<3>();
  acc.tail<3>() = p_.kp_rot * e_r - kd_r * v.tail<3>();
  Eigen::Matrix<double, 6, 1> f = lambda * acc;
  bool clamped = false;
  const double fn = f.head<3>().norm(), mn = f.tail<3>().norm();
  if (fn > p_.max_force) { f.head<3>() *= p_.max_force / fn; clamped = true; }
  if (mn > p_.max_moment) { f.tail<3>() *= p_.max_moment / mn; clamped = true; }

  // Nullspace posture: tau_0 = M (kp_n (q0 - q) - kd_n qd), projected with the dynamically
  // consistent N^T = I - J^T Jbar^T, Jbar = M^-1 J^T Lambda.
  const double kd_n = 2 * std::sqrt(p_.kp_null);
  const Vec7 tau0 = m * (p_.kp_null * (p_.posture - s.q) - kd_n * s.qd);
  const Eigen::Matrix<double, 7, 6> jbar = minv_jt * lambda;
  const Mat7 nt = Mat7::Identity() - j.transpose() * jbar.transpose();

  Vec7 tau = j.transpose() * f + nt * tau0 + model_.gravity(frames_) +
             joint_limit_torque(model_, s.q, p_.limit_margin, p_.limit_torque);
  tau = tau.cwiseMax(-model_.effort()).cwiseMin(model_.effort());
  if (debug) {
    debug->position_error = e_p;
    debug->rotation_error = e_r;
    debug->wrench = f;
    debug->force_clamped = clamped;
  }
  return tau;
}

}  // namespace lane
