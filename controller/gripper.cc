#include "controller/gripper.h"

#include <algorithm>

namespace lane {

double finger_force(const GripperParams& p, double q, double qd, double target_width) {
  const double f = p.kp * (0.5 * target_width - q) - p.kd * qd;
  return std::clamp(f, -p.max_force, p.max_force);
}

}  // namespace lane
