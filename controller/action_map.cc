#include "controller/action_map.h"

#include <algorithm>
#include <cmath>

namespace lane {

int sanitize_action(Action* a) {
  int bad = 0;
  for (float& x : *a) {
    if (!std::isfinite(x)) { x = 0.f; ++bad; }
    else if (x > 1.f) { x = 1.f; ++bad; }
    else if (x < -1.f) { x = -1.f; ++bad; }
  }
  return bad;
}

Eigen::Isometry3d target_from_action(const Eigen::Isometry3d& tool, const Action& a,
                                     const ActionLimits& lim) {
  Eigen::Isometry3d t = tool;
  t.translation() += lim.max_translation * Eigen::Vector3d(a[0], a[1], a[2]);
  const Eigen::Vector3d r = lim.max_rotation * Eigen::Vector3d(a[3], a[4], a[5]);
  const double angle = r.norm();
  if (angle > 1e-12) t.linear() = Eigen::AngleAxisd(angle, r / angle) * tool.linear();
  return t;
}

Eigen::Matrix3d limit_turn(const Eigen::Matrix3d& target, const Eigen::Matrix3d& home,
                           double max_turn) {
  const Eigen::Quaterniond qh(home), qt(target);
  const double turn = qh.angularDistance(qt);
  if (turn <= max_turn) return target;
  return qh.slerp(max_turn / turn, qt).toRotationMatrix();
}

double gripper_width_from_action(float g, const ActionLimits& lim) {
  const double c = std::clamp(static_cast<double>(g), -1.0, 1.0);
  return lim.max_width * 0.5 * (1.0 - c);
}

}  // namespace lane
