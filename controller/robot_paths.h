// Where the shipped robot description lives (source tree path baked in at build time;
// $LANE_ROBOT_URDF overrides it). Thread-safe.
#pragma once

#include <string>

namespace lane {

std::string default_robot_urdf();

}  // namespace lane
