#include "controller/demonstrator.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "controller/osc_controller.h"

namespace lane {

double body_yaw(const Eigen::Quaterniond& q) {
  const Eigen::Vector3d x = q * Eigen::Vector3d::UnitX();
  return std::atan2(x.y(), x.x());
}

namespace {

constexpr double kPi = 3.14159265358979323846;

// Tool pointing down (z to -z world), fingers along world y rotated by `yaw`.
Eigen::Matrix3d down(double yaw) {
  return (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

// Grasp yaw for a body with 90-degree symmetry, folded into [-pi/4, pi/4].
double square_yaw(const Eigen::Quaterniond& q) {
  double y = body_yaw(q);
  while (y > kPi / 4) y -= kPi / 2;
  while (y < -kPi / 4) y += kPi / 2;
  return y;
}

float clip(double x) { return static_cast<float>(std::clamp(x, -1.0, 1.0)); }

// Proportional move of the tool toward (p, R); `gain` = fraction of the error commanded.
Action move_to(const TaskState& s, const Eigen::Vector3d& p, const Eigen::Matrix3d& r,
               double gripper, const ActionLimits& lim, double gain = 1.6) {
  const Eigen::Vector3d dp = (p - s.tool.translation()) * gain / lim.max_translation;
  const Eigen::Vector3d dr = rotation_error(r, s.tool.linear()) * gain / lim.max_rotation;
  return {clip(dp.x()), clip(dp.y()), clip(dp.z()), clip(dr.x()),
          clip(dr.y()), clip(dr.z()), clip(gripper)};
}

double xy_dist(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return (a - b).head<2>().norm();
}

double rot_dist(const TaskState& s, const Eigen::Matrix3d& r) {
  return rotation_error(r, s.tool.linear()).norm();
}

class ReachDemo : public Demonstrator {
 public:
  explicit ReachDemo(const ActionLimits& l) : lim_(l) {}
  void reset() override {}
  Action act(const TaskState& s) override {
    return move_to(s, s.goal, down(0), -1, lim_, 2.0);
  }
 private:
  ActionLimits lim_;
};

// Pick body 0, then (place mode) carry it to a place target and release.
class PickDemo : public Demonstrator {
 public:
  enum class Place { kNone, kOnBody1, kBin };
  PickDemo(const ActionLimits& l, Place place) : lim_(l), place_(place) {}
  void reset() override { phase_ = 0; count_ = 0; }
  Action act(const TaskState& s) override {
    const BodyState& b = s.bodies.at(0);
    const bool can = place_ == Place::kBin;
    const double yaw = can ? 0.0 : grasp_yaw(s);
    const Eigen::Matrix3d r = down(yaw);
    const Eigen::Vector3d tool = s.tool.translation();
    // Grasp height: cube centre (slightly below for short cubes); can upper half.
    const double grasp_z = can ? b.pos.z() + 0.015 : std::max(b.pos.z() - 0.002, 0.012);
    const Eigen::Vector3d above(b.pos.x(), b.pos.y(), grasp_z + 0.07);
    const Eigen::Vector3d at(b.pos.x(), b.pos.y(), grasp_z);
    switch (phase_) {
      case 0:  // hover above, open, aligned
        if (xy_dist(tool, above) < 0.006 && std::abs(tool.z() - above.z()) < 0.02 &&
            rot_dist(s, r) < 0.04)
          next();
        return move_to(s, above, r, -1, lim_);
      case 1:  // descend
        if (std::abs(tool.z() - at.z()) < 0.006 && xy_dist(tool, at) < 0.008) next();
        return move_to(s, at, r, -1, lim_);
      case 2:  // close
        if (++count_ >= 5) { next(); offset_ = b.pos - tool; }
        return move_to(s, at, r, 1, lim_);
      case 3: {  // lift
        const Eigen::Vector3d up(at.x(), at.y(), place_ == Place::kNone ? at.z() + 0.12
                                                                       : carry_z(s));
        if (place_ != Place::kNone && tool.z() > up.z() - 0.015) next();
        return move_to(s, up, r, 1, lim_);
      }
      case 4: {  // carry over the place target
        const Eigen::Vector3d dst = place_xy(s) + Eigen::Vector3d(0, 0, carry_z(s));
        if (xy_dist(tool, dst) < 0.008) next();
        return move_to(s, dst, r, 1, lim_);
      }
      case 5: {  // lower
        const Eigen::Vector3d dst = place_xy(s) + Eigen::Vector3d(0, 0, release_z(s));
        if (std::abs(tool.z() - dst.z()) < 0.006) next();
        return move_to(s, dst, r, 1, lim_);
      }
      case 6: {  // open and hold
        const Eigen::Vector3d dst = place_xy(s) + Eigen::Vector3d(0, 0, release_z(s));
        if (++count_ >= 4) next();
        return move_to(s, dst, r, -1, lim_);
      }
      default: {  // retreat upward, open
        const Eigen::Vector3d dst(tool.x(), tool.y(), release_z(s) + 0.08);
        return move_to(s, dst, r, -1, lim_);
      }
    }
  }

 private:
  void next() { ++phase_; count_ = 0; }
  // A cube's grasp yaw (90-degree symmetric). Stacking: of the two finger axes, the one more
  // across the line to the base cube, so that no finger lands on it.
  double grasp_yaw(const TaskState& s) const {
    const double y = square_yaw(s.bodies.at(0).rot);
    if (place_ != Place::kOnBody1) return y;
    const Eigen::Vector2d to_b = (s.bodies.at(1).pos - s.bodies.at(0).pos).head<2>().normalized();
    auto along = [&](double yaw) {
      return std::abs(Eigen::Vector2d(-std::sin(yaw), std::cos(yaw)).dot(to_b));
    };
    const double other = y > 0 ? y - kPi / 2 : y + kPi / 2;
    return along(other) < along(y) ? other : y;
  }
  // Tool xy that puts the held body over the target.
  Eigen::Vector3d place_xy(const TaskState& s) const {
    Eigen::Vector3d t = place_ == Place::kOnBody1 ? s.bodies.at(1).pos : s.goal;
    t -= offset_;
    t.z() = 0;
    return t;
  }
  double carry_z(const TaskState& s) const {
    return place_ == Place::kBin ? 0.2 : s.bodies.at(1).pos.z() + 0.12;
  }
  // Tool height at release: body bottom just above the support surface.
  double release_z(const TaskState& s) const {
    const BodyState& b = s.bodies.at(0);
    const double half = 0.5 * b.size.z();
    double support = place_ == Place::kOnBody1
                         ? s.bodies.at(1).pos.z() + 0.5 * s.bodies.at(1).size.z()
                         : s.goal.z() + 0.03;
    return support + half + 0.006 - offset_.z();
  }
  ActionLimits lim_;
  Place place_;
  int phase_ = 0, count_ = 0;
  Eigen::Vector3d offset_ = Eigen::Vector3d::Zero();
};

// Door push: push the panel open near its free edge with the closed gripper.
class DoorPushDemo : public Demonstrator {
 public:
  explicit DoorPushDemo(const ActionLimits& l) : lim_(l) {}
  void reset() override { phase_ = 0; }
  Action act(const TaskState& s) override {
    const Eigen::Matrix3d r = down(0);
    const Eigen::Vector3d n = s.goal_normal;
    const Eigen::Vector3d tool = s.tool.translation();
    if (phase_ == 0) {
      const Eigen::Vector3d pre = s.goal - 0.05 * n;
      if ((tool - pre).norm() < 0.012) phase_ = 1;
      return move_to(s, pre, r, 1, lim_);
    }
    return move_to(s, s.goal + 0.06 * n, r, 1, lim_);
  }
 private:
  ActionLimits lim_;
  int phase_ = 0;
};

// Door (latched), as the LaNE authors' door demos open it: translation only (every rotation
// command 0), the gripper open throughout. The fingers open along world y, across the lever, and
// the hand is 0.2 m long that way: it cannot straddle the lever (its end would be in the panel),
// so the panel-side fingertip presses the lever down near its hub past the latch's release
// (1.16 rad), and the hand pulls toward the robot while it presses: the fingertip hooks the
// lever by friction and drags the door open, the target following the lever round the hinge.
// The first builds' grasp-and-roll demonstrator is DoorGraspRollDemo (style "grasp_roll").
class DoorPressDemo : public Demonstrator {
 public:
  explicit DoorPressDemo(const ActionLimits& l) : lim_(l) {}
  void reset() override { phase_ = 0; }
  Action act(const TaskState& s) override {
    const Eigen::Vector3d n = s.goal_normal, tool = s.tool.translation();
    // The lever runs from its hub toward the hinge (the panel's -x), kOut in front of the panel's
    // centre plane. The finger (2.2 cm wide) is centred kAlong from the pivot: the hand's 5 cm
    // then clears the hub (2 cm radius) by 1 cm, and the lever, tilting away from the pivot,
    // bears on the finger's near edge, 4.4 cm out, to acos(0.044 / 0.15) = 73 degrees. The TCP
    // is kFinger along world y from that finger's centre and 9 mm above its tip.
    const Eigen::Vector3d panel_x = n.cross(Eigen::Vector3d::UnitZ()).normalized();
    const Eigen::Vector3d contact = s.handle_pivot - kAlong * panel_x + kOut * n;
    const Eigen::Vector3d tcp = contact + Eigen::Vector3d(0, kFinger, 0);
    const double lever_top = s.handle_pivot.z() + 0.02;
    switch (phase_) {
      case 0: {  // the fingertip above the lever
        const Eigen::Vector3d above(tcp.x(), tcp.y(), lever_top + 0.009 + kHover);
        if ((tool - above).norm() < 0.006) phase_ = 1;
        return translate_to(s, above);
      }
      case 1:  // press it down past the release
        if (s.handle > kPressed) phase_ = 2;
        return translate_to(s, {tcp.x(), tcp.y(), s.handle_pivot.z() - kDepth});
      default:  // pull toward the robot, pressing: the door follows the fingertip
        return translate_to(s, Eigen::Vector3d(tcp.x(), tcp.y(), s.handle_pivot.z() - kDepth) + kPull * n);
    }
  }
 private:
  static constexpr double kAlong = 0.055, kOut = 0.10, kFinger = 0.05, kHover = 0.04, kDepth = 0.15;
  static constexpr double kPressed = 1.22, kPull = 0.06;  // 70 degrees: past the release (66)
  // A proportional move with the gripper open and no rotation command.
  Action translate_to(const TaskState& s, const Eigen::Vector3d& p) const {
    Action a = move_to(s, p, s.tool.linear(), -1, lim_);
    a[3] = a[4] = a[5] = 0.f;
    return a;
  }
  ActionLimits lim_;
  int phase_ = 0;
};

// Door (latched), the first builds' demonstrations: approach the lever along the panel normal, grasp it top and bottom, turn it up
// past the latch's release by rolling the hand with it (robosuite's latch releases either way;
// turning it down from this approach runs joint 7 into its limit), then pull along the panel
// normal while holding it turned.
class DoorGraspRollDemo : public Demonstrator {
 public:
  explicit DoorGraspRollDemo(const ActionLimits& l) : lim_(l) {}
  void reset() override { phase_ = 0; count_ = 0; }
  Action act(const TaskState& s) override {
    const Eigen::Vector3d n = s.goal_normal, tool = s.tool.translation();
    const Eigen::Vector3d axis = -n;  // handle angle > 0 turns the lever down about -n
    // Hand pointing at the panel (tool z = -n), fingers vertical (tool y = world z) at phi = 0.
    Eigen::Matrix3d level;
    level.col(2) = -n;
    level.col(1) = Eigen::Vector3d::UnitZ();
    level.col(0) = level.col(1).cross(level.col(2));
    // Hand orientation gripping the lever at angle phi; grasp point turned to phi.
    auto hand = [&](double phi) { return Eigen::Matrix3d(Eigen::AngleAxisd(phi, axis) * level); };
    auto grasp_at = [&](double phi) {
      return Eigen::Vector3d(s.handle_pivot +
                             Eigen::AngleAxisd(phi - s.handle, axis) * (s.goal - s.handle_pivot));
    };
    // The handle is pressed toward its stop (-1.57 rad): the compliant arm lags its target, and
    // the spring (1 N m/rad) pushes back. |-1.25| rad is past the latch's release (1.16).
    constexpr double kStop = -1.57, kTurned = -1.25;
    switch (phase_) {
      case 0: {  // in front of the grasp point, open, fingers above and below the lever
        const Eigen::Vector3d front = s.goal + 0.08 * n;
        if ((tool - front).norm() < 0.01 && rot_dist(s, hand(0)) < 0.05) next();
        return move_to(s, front, hand(0), -1, lim_);
      }
      case 1:  // onto the lever
        if ((tool - s.goal).norm() < 0.008) next();
        return move_to(s, s.goal, hand(0), -1, lim_);
      case 2:  // close
        if (++count_ >= 5) next();
        return move_to(s, s.goal, hand(0), 1, lim_);
      case 3: {  // turn the lever up, a step of the arc at a time
        if (s.handle < kTurned) next();
        const double phi = std::max(s.handle - 0.5, kStop);
        return move_to(s, grasp_at(phi), hand(phi), 1, lim_);
      }
      default:  // pull the door open, keeping the lever turned
        return move_to(s, grasp_at(kStop) + 0.07 * n, hand(kStop), 1, lim_);
    }
  }
 private:
  void next() { ++phase_; count_ = 0; }
  ActionLimits lim_;
  int phase_ = 0, count_ = 0;
};

// Drawer: hook the closed fingers behind the handle bar and pull toward the robot.
class DrawerDemo : public Demonstrator {
 public:
  explicit DrawerDemo(const ActionLimits& l) : lim_(l) {}
  void reset() override { phase_ = 0; }
  Action act(const TaskState& s) override {
    const Eigen::Matrix3d r = down(0);
    const Eigen::Vector3d tool = s.tool.translation();
    // Gap between bar and drawer front is on the +x side of the bar.
    const Eigen::Vector3d hook = s.goal + Eigen::Vector3d(0.022, 0, -0.006);
    const Eigen::Vector3d above = hook + Eigen::Vector3d(0, 0, 0.06);
    switch (phase_) {
      case 0:
        if (xy_dist(tool, above) < 0.005 && std::abs(tool.z() - above.z()) < 0.02) phase_ = 1;
        return move_to(s, above, r, 1, lim_);
      case 1:
        if (std::abs(tool.z() - hook.z()) < 0.006) phase_ = 2;
        return move_to(s, hook, r, 1, lim_);
      default:
        return move_to(s, hook - Eigen::Vector3d(0.08, 0, 0), r, 1, lim_);
    }
  }
 private:
  ActionLimits lim_;
  int phase_ = 0;
};

}  // namespace

std::unique_ptr<Demonstrator> make_demonstrator(const std::string& task, const ActionLimits& lim,
                                                const std::string& style) {
  if (!style.empty()) {
    if (task == "door" && style == "grasp_roll") return std::make_unique<DoorGraspRollDemo>(lim);
    throw std::invalid_argument("no demonstrator style '" + style + "' for task '" + task + "'");
  }
  if (task == "reach") return std::make_unique<ReachDemo>(lim);
  if (task == "lift" || task == "lift20") return std::make_unique<PickDemo>(lim, PickDemo::Place::kNone);
  if (task == "stack") return std::make_unique<PickDemo>(lim, PickDemo::Place::kOnBody1);
  if (task == "pickplace") return std::make_unique<PickDemo>(lim, PickDemo::Place::kBin);
  if (task == "door") return std::make_unique<DoorPressDemo>(lim);
  if (task == "door_push") return std::make_unique<DoorPushDemo>(lim);
  if (task == "drawer") return std::make_unique<DrawerDemo>(lim);
  throw std::invalid_argument("unknown task '" + task + "'");
}

}  // namespace lane
