#include "controller/robot_paths.h"

#include <cstdlib>

namespace lane {

std::string default_robot_urdf() {
  if (const char* p = std::getenv("LANE_ROBOT_URDF")) return p;
  return LANE_ROBOT_URDF_PATH;
}

}  // namespace lane
