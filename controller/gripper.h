// Parallel-jaw gripper: a force-limited PD law per finger toward half the commanded width.
// Pure function; thread-safe.
#pragma once

namespace lane {

struct GripperParams {
  double kp = 2000;        // N/m
  double kd = 40;          // N s/m
  double max_force = 40;   // N per finger (grasp force)
};

// Force (N) along the finger's joint axis; target_width in m (both fingers together).
double finger_force(const GripperParams& p, double q, double qd, double target_width);

}  // namespace lane
