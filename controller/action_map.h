// Policy action -> controller targets: a in [-1,1]^7 = (dx,dy,dz, droll,dpitch,dyaw, gripper);
// translation <= max_translation m and rotation <= max_rotation rad per axis per policy step,
// applied to the current tool pose (world frame); gripper -1 = open (max width), +1 = closed.
// Pure functions; thread-safe.
#pragma once

#include <Eigen/Geometry>

#include <array>

namespace lane {

using Action = std::array<float, 7>;

struct ActionLimits {
  double max_translation = 0.05;  // m per policy step
  double max_rotation = 0.5;      // rad per axis per policy step
  double max_width = 0.08;        // m, gripper fully open
};

// Replaces NaN/inf by 0 and clamps to [-1,1]; returns how many entries were changed.
int sanitize_action(Action* a);

Eigen::Isometry3d target_from_action(const Eigen::Isometry3d& tool, const Action& a,
                                     const ActionLimits& lim);
double gripper_width_from_action(float g, const ActionLimits& lim);

// The orientation workspace: `target` turned back toward `home` (on the shortest arc) so that it
// is at most `max_turn` rad from it; returned unchanged when already within (or max_turn >= pi).
Eigen::Matrix3d limit_turn(const Eigen::Matrix3d& target, const Eigen::Matrix3d& home,
                           double max_turn);

}  // namespace lane
