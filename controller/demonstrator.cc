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
    const Eigen::Matrix3d rp = tilt(s) * r;  // the hand's orientation from the carry on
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
        if (xy_dist(tool, dst) < 0.008 && (place_ != Place::kBin || rot_dist(s, rp) < 0.05)) next();
        return move_to(s, dst, rp, 1, lim_);
      }
      case 5: {  // lower
        const Eigen::Vector3d dst = place_xy(s) + Eigen::Vector3d(0, 0, release_z(s));
        if (std::abs(tool.z() - dst.z()) < 0.006) next();
        return move_to(s, dst, rp, 1, lim_);
      }
      case 6: {  // open and hold
        const Eigen::Vector3d dst = place_xy(s) + Eigen::Vector3d(0, 0, release_z(s));
        if (++count_ >= 4) next();
        return move_to(s, dst, rp, -1, lim_);
      }
      default: {  // retreat upward, open
        const Eigen::Vector3d dst(tool.x(), tool.y(), release_z(s) + 0.08);
        return move_to(s, dst, rp, -1, lim_);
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
  // The can's drop points beyond kUpright from the base are reached with the hand tilted about
  // the horizontal axis across the line from the base, the fingers leaning outward: kTilt at
  // kFar (measured reach: docs/ENV.md, "The can's reach"). Identity for the other tasks.
  Eigen::Matrix3d tilt(const TaskState& s) const {
    if (place_ != Place::kBin) return Eigen::Matrix3d::Identity();
    const Eigen::Vector3d radial(s.goal.x(), s.goal.y(), 0);
    const double f = std::clamp((radial.norm() - kUpright) / (kFar - kUpright), 0.0, 1.0);
    const Eigen::Vector3d across = Eigen::Vector3d::UnitZ().cross(radial.normalized());
    return Eigen::AngleAxisd(-f * kTilt, across).toRotationMatrix();
  }
  // The held body's centre from the tool, the hand turned as it is at the place.
  Eigen::Vector3d held_offset(const TaskState& s) const { return tilt(s) * offset_; }
  // Tool xy that puts the held body over the target.
  Eigen::Vector3d place_xy(const TaskState& s) const {
    Eigen::Vector3d t = place_ == Place::kOnBody1 ? s.bodies.at(1).pos : s.goal;
    t -= held_offset(s);
    t.z() = 0;
    return t;
  }
  double carry_z(const TaskState& s) const {
    return place_ == Place::kBin ? 0.2 : s.bodies.at(1).pos.z() + 0.12;
  }
  // Tool height at release: body bottom just above the support surface (a tilted can's lowest
  // rim: half its height and its radius projected on the vertical).
  double release_z(const TaskState& s) const {
    const BodyState& b = s.bodies.at(0);
    const double c = tilt(s)(2, 2), sn = std::sqrt(std::max(0.0, 1 - c * c));
    const double half = 0.5 * b.size.z() * c + b.size.x() * sn;  // a cylinder's size.x: its radius
    double support = place_ == Place::kOnBody1
                         ? s.bodies.at(1).pos.z() + 0.5 * s.bodies.at(1).size.z()
                         : s.goal.z() + 0.03;
    return support + half + 0.006 - held_offset(s).z();
  }
  static constexpr double kUpright = 0.80, kFar = 0.88, kTilt = 35 * kPi / 180;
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

// Door (latched), as the LaNE authors' door demos open it: the gripper open throughout, the
// hand moving by translation only, its orientation held at the start's (pointing down). The
// fingers open along world y, across the lever: the hand straddles the lever, the panel-side
// finger between panel and lever, and
//   1. from above, the palm's underside presses the lever down past the latch's release
//      (1.16 rad), the hand following the lever's turn toward the pivot (as the authors' target
//      follows the moving handle site) until the palm's near edge is kNear from the pivot;
//   2. pulled toward the robot while it presses, the lever drags the door open by friction;
//   3. the door cracked past the latch (kCracked), the hand rises to the lever's height, the
//      lever springing back under the palm, still pulling;
//   4. the panel-side finger, now level with the lever, hooks it and pulls the door open.
// Rotation commands only hold the orientation: this env re-bases the target orientation on the
// measured one every step (as robosuite's OSC does), and with zero rotation commands the press's
// contact torques turn the hand by up to 80 degrees and no door opens (DECISIONS, "Door demos as
// the authors make them").
// The first builds' grasp-and-roll demonstrator is DoorGraspRollDemo (style "grasp_roll").
class DoorPressDemo : public Demonstrator {
 public:
  explicit DoorPressDemo(const ActionLimits& l) : lim_(l) {}
  void reset() override { phase_ = 0; }
  Action act(const TaskState& s) override {
    const Eigen::Vector3d n = s.goal_normal, tool = s.tool.translation();
    const Eigen::Vector3d panel_x = n.cross(Eigen::Vector3d::UnitZ()).normalized();
    const double out = (s.goal - s.handle_pivot).dot(n);  // lever centre line to panel centre plane
    const double th = std::abs(s.handle);
    // The hand's centre `beyond` further out than the lever's centre line: midway between the
    // palm's panel-side end touching the panel and the panel-side finger touching the lever
    // (the hand keeps world axes; the panel is turned by up to 0.25 rad).
    const double c = std::abs(n.y()), sn = std::abs(n.x());
    const double beyond_lo = kPanelHalf + kPalmHalfLen * c + kPalmHalfWid * sn - out;
    const double beyond_hi = -kLeverHalf + kFingerIn * c - kFingerHalfWid * sn;
    const double beyond = 0.5 * (beyond_lo + beyond_hi);
    // The TCP with the hand's centre h from the pivot along the lever and the palm's underside
    // at height palm_z.
    auto over = [&](double h, double palm_z) {
      Eigen::Vector3d p = s.handle_pivot - h * panel_x + (out + beyond) * n;
      p.z() = palm_z - kPalm;
      return p;
    };
    const double lever_top = s.handle_pivot.z() + kLeverHalfHeight;
    const Eigen::Vector3d press =
        over(std::max(kReach * std::cos(th), kNear) + kPalmHalfWid, s.handle_pivot.z() - kDepth);
    switch (phase_) {
      case 0: {  // above the lever, the fingers either side of it
        const Eigen::Vector3d above = over(kReach + kPalmHalfWid, lever_top + kHover);
        if ((tool - above).norm() < 0.01) phase_ = 1;
        return hold(s, above);
      }
      case 1:  // press it down past the release
        if (th > kPressed) phase_ = 2;
        return hold(s, press);
      case 2:  // pull, pressing: the door moves past the latch
        if (s.joint > kCracked) phase_ = 3;
        return hold(s, press + kPull * n);
      case 3: {  // rise to the lever, still pulling
        const Eigen::Vector3d up = over(kReach, lever_top) + kPull * n;
        if (tool.z() > up.z() - 0.01) phase_ = 4;
        return hold(s, up);
      }
      default:  // the finger hooks the lever: pull the door open, the target going round with it
        return hold(s, over(kReach, lever_top) + kPullOpen * n);
    }
  }
 private:
  // The door's and the hand's geometry (tasks.cc Door, panda.urdf), m.
  static constexpr double kPanelHalf = 0.02, kLeverHalf = 0.015, kLeverHalfHeight = 0.02;
  static constexpr double kPalmHalfLen = 0.1, kPalmHalfWid = 0.025, kPalm = 0.046;
  static constexpr double kFingerIn = 0.04, kFingerHalfWid = 0.011;
  // The motion: where the palm first bears on the lever, its nearest approach to the pivot, how
  // far below the pivot the palm is sent, the hover above the lever, the pulls, m.
  static constexpr double kReach = 0.12, kNear = 0.047, kDepth = 0.10, kHover = 0.07;
  static constexpr double kPull = 0.02, kPullOpen = 0.10;
  // The lever's angle that starts the pull (the release is 1.16) and the door's angle (rad) past
  // which the latch stays open (it closes again below 0.0125 with the lever up).
  static constexpr double kPressed = 1.17, kCracked = 0.06;
  // A proportional move with the gripper open, holding the hand's start orientation.
  Action hold(const TaskState& s, const Eigen::Vector3d& p) const {
    return move_to(s, p, down(0), -1, lim_);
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
