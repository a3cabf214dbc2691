// What the renderer draws: a list of coloured primitives with world poses, rebuilt from the
// simulation state each frame. Plain value types.
#pragma once

#include <vector>

#include "controller/robot_model.h"

namespace lane {

struct Drawable {
  Primitive shape;  // shape.origin = world pose
};

using Scene = std::vector<Drawable>;

// Pinhole camera: OpenGL-style look-at with vertical field of view.
struct Camera {
  Eigen::Vector3d eye = Eigen::Vector3d(1.2, 0, 0.6);
  Eigen::Vector3d target = Eigen::Vector3d(0.5, 0, 0.05);
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  double fovy_deg = 45;
  double z_near = 0.01, z_far = 5;
};

}  // namespace lane
