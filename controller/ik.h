// Damped-least-squares inverse kinematics of the tool pose (used to place the arm at reset).
// Pure function of the model; thread-safe.
#pragma once

#include "controller/robot_model.h"

namespace lane {

// Iterates from `seed`; returns true when within 1e-4 m / 1e-3 rad. Joints stay in limits.
bool solve_ik(const RobotModel& model, const Eigen::Isometry3d& target, const Vec7& seed,
              Vec7* q, int iterations = 200);

}  // namespace lane
