#include "actor/tasks.h"

#include <cmath>

namespace lane {
namespace {

constexpr double kPi = 3.14159265358979323846;

const Eigen::Vector4f kRed(0.90f, 0.12f, 0.10f, 1.f);
const Eigen::Vector4f kGreen(0.15f, 0.75f, 0.20f, 1.f);
const Eigen::Vector4f kYellow(0.95f, 0.80f, 0.10f, 1.f);
const Eigen::Vector4f kWood(0.72f, 0.56f, 0.38f, 1.f);
const Eigen::Vector4f kDarkWood(0.45f, 0.30f, 0.18f, 1.f);
const Eigen::Vector4f kSteel(0.35f, 0.45f, 0.60f, 1.f);

double uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

Eigen::Isometry3d pose(const Eigen::Vector3d& p, double yaw = 0) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = p;
  t.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  return t;
}

Part box_part(const Eigen::Vector3d& size, const Eigen::Vector3d& at, const Eigen::Vector4f& c) {
  Part p;
  p.shape.kind = Primitive::kBox;
  p.shape.size = size;
  p.shape.origin = pose(at);
  p.shape.rgba = c;
  return p;
}

class Reach : public Task {
 public:
  const char* name() const override { return "reach"; }
  int max_steps() const override { return 30; }
  Eigen::Vector3d home() const override { return {0.42, 0.0, 0.25}; }
  void build(SimWorld& w, std::mt19937_64&) override {
    Primitive m;
    m.kind = Primitive::kSphere;
    m.size = Eigen::Vector3d::Constant(0.02);
    m.origin = pose(target_);
    m.rgba = kRed;
    w.add_marker(m);
  }
  void fill(const SimWorld&, TaskState* s) const override { s->goal = target_; }
  bool success(const TaskState& s) const override {
    return (s.tool.translation() - s.goal).norm() < 0.03;
  }
 private:
  Eigen::Vector3d target_{0.55, 0.12, 0.13};
};

// Lift a cube 4-4.4 cm on a side (robosuite's Lift: half-sizes 0.020-0.022, +-3 cm, any yaw; a
// cube's yaw modulo 90 degrees). Two poses of it:
// - lift: as the LaNE authors run robosuite's (10 Hz in configs/lift.yaml): the cube at the
//   table's centre, 0.56 m ahead of the base, the hand starting 0.46 m ahead and 0.21 m up
//   (robosuite's Panda home relative to its base, 21 cm from the cube); success when the cube's
//   centre is more than 4 cm above the table (robosuite's rule: about 2 cm of lift).
// - lift20: the lift of every RESULTS block before issue 50 (20 Hz in configs/lift20.yaml): the
//   cube 0.50 m ahead, the hand 13 cm from it, success after 4 cm of lift.
struct LiftSpec {
  const char* name;
  double cube_x;
  Eigen::Vector3d home;
  bool robosuite_rule;  // centre above 4 cm, else raised 4 cm
};

class Lift : public Task {
 public:
  explicit Lift(const LiftSpec& spec) : spec_(spec) {}
  const char* name() const override { return spec_.name; }
  int max_steps() const override { return 40; }
  Eigen::Vector3d home() const override { return spec_.home; }
  void build(SimWorld& w, std::mt19937_64& rng) override {
    const double s = uniform(rng, 0.04, 0.044);
    const double x = spec_.cube_x + uniform(rng, -0.03, 0.03), y = uniform(rng, -0.03, 0.03);
    const double yaw = uniform(rng, -kPi / 4, kPi / 4);
    cube_ = w.add_box(Eigen::Vector3d::Constant(s), pose({x, y, s / 2}, yaw), 0.1, kRed);
    z0_ = s / 2;
  }
  void fill(const SimWorld& w, TaskState* s) const override { s->bodies = {w.body(cube_)}; }
  bool success(const TaskState& s) const override {
    const double z = s.bodies.at(0).pos.z();
    return spec_.robosuite_rule ? z > 0.04 : z > z0_ + 0.04;
  }
 private:
  LiftSpec spec_;
  int cube_ = -1;
  double z0_ = 0.02;
};

// robosuite's Stack: a 4 cm red cube A and a 5 cm green cube B placed uniformly within +-8 cm of
// the table centre at any yaw, their centres more than the sum of their half-diagonals apart
// (robosuite's ensure_valid_placement, re-drawing B). Success as robosuite's r_stack: A lifted
// (centre > 4 cm above the table), touching B, and not held (not both fingers on A).
class Stack : public Task {
 public:
  const char* name() const override { return "stack"; }
  int max_steps() const override { return 80; }
  Eigen::Vector3d home() const override { return {0.5, 0.0, 0.2}; }
  void build(SimWorld& w, std::mt19937_64& rng) override {
    const Eigen::Vector2d centre(0.56, 0.0);  // robosuite: table centre 0.56 m ahead of the base
    const double ra = 0.02 * std::sqrt(2.0), rb = 0.025 * std::sqrt(2.0);
    const Eigen::Vector2d pa = centre + Eigen::Vector2d(uniform(rng, -0.08, 0.08),
                                                        uniform(rng, -0.08, 0.08));
    const double yaw_a = uniform(rng, 0, 2 * kPi);
    Eigen::Vector2d pb;
    do {
      pb = centre + Eigen::Vector2d(uniform(rng, -0.08, 0.08), uniform(rng, -0.08, 0.08));
    } while ((pb - pa).norm() <= ra + rb);
    const double yaw_b = uniform(rng, 0, 2 * kPi);
    a_ = w.add_box(Eigen::Vector3d::Constant(0.04), pose({pa.x(), pa.y(), 0.02}, yaw_a), 0.064,
                   kRed);
    b_ = w.add_box(Eigen::Vector3d::Constant(0.05), pose({pb.x(), pb.y(), 0.025}, yaw_b), 0.125,
                   kGreen);
  }
  void fill(const SimWorld& w, TaskState* s) const override {
    s->bodies = {w.body(a_), w.body(b_)};
    s->touching = w.bodies_touch(a_, b_);
    s->fingers_on_body = w.fingers_touching(a_);
  }
  bool success(const TaskState& s) const override {
    return s.bodies.at(0).pos.z() > 0.04 && s.touching && s.fingers_on_body < 2;
  }
 private:
  int a_ = -1, b_ = -1;
};

// robosuite's PickPlaceCan: two bins 0.39 x 0.49 m (10 cm walls) on the table, the source bin
// centred at (0.6, -0.15) and the target bin at (0.6, 0.38) from the robot base, the target
// divided into four compartments. The can starts within +-(0.145 - r) x +-(0.195 - r) m of the
// source bin's centre at any yaw (robosuite's sampler with ensure_object_boundary_in_range); success as robosuite's: the can's centre
// inside its compartment (the one farther from the robot on the +y side) below the walls' top,
// and the gripper more than 4.24 cm from it (robosuite: 1 - tanh(10 d) < 0.6).
class PickPlace : public Task {
 public:
  const char* name() const override { return "pickplace"; }
  int max_steps() const override { return 120; }
  Eigen::Vector3d home() const override { return {0.5, 0.1, 0.25}; }
  Camera front_view() const override {
    Camera c;
    c.eye = Eigen::Vector3d(1.25, 0.12, 0.85);
    c.target = Eigen::Vector3d(0.56, 0.12, 0.02);
    c.fovy_deg = 45;
    return c;
  }
  // The target bin reaches y = 0.625: the box ends past it (the arm's reach, not the box, limits
  // where the hand can go: docs/ENV.md).
  Box workspace() const override { return {{0.2, -0.45, 0.003}, {0.85, 0.65, 0.5}}; }
  void build(SimWorld& w, std::mt19937_64& rng) override {
    add_bin(w, kSource, false);
    add_bin(w, kTarget, true);
    // robosuite's visual copy of the can at its compartment's centre (no collision): the goal
    // is seen.
    Primitive goal;
    goal.kind = Primitive::kCylinder;
    goal.size = Eigen::Vector3d(kRadius, kRadius, kHeight);
    goal.origin = pose({kTarget.x() + kHalf.x() / 2, kTarget.y() + kHalf.y() / 2, kFloor + kHeight / 2});
    goal.rgba = kYellow;
    w.add_marker(goal);
    // robosuite's sampler: +-(half size - 5 cm), less the can's radius (its outline inside).
    const double rx = kHalf.x() - 0.05 - kRadius, ry = kHalf.y() - 0.05 - kRadius;
    const double x = kSource.x() + uniform(rng, -rx, rx), y = kSource.y() + uniform(rng, -ry, ry);
    can_ = w.add_cylinder(kRadius, kHeight, pose({x, y, kFloor + kHeight / 2}, uniform(rng, 0, 2 * kPi)),
                          0.2, kYellow, 0.95);
    // The demonstrator's drop point: anywhere in the compartment 4.5 cm in from its walls, within
    // the arm's reach with the hand tilted (kReach from the base; docs/ENV.md, "The can's reach").
    do {
      drop_ = Eigen::Vector3d(uniform(rng, kTarget.x() + kInset, kTarget.x() + kHalf.x() - kInset),
                              uniform(rng, kTarget.y() + kInset, kTarget.y() + kHalf.y() - kInset),
                              kFloor);
    } while (drop_.head<2>().norm() > kReach);
  }
  void fill(const SimWorld& w, TaskState* s) const override {
    s->bodies = {w.body(can_)};
    s->goal = drop_;
  }
  bool success(const TaskState& s) const override {
    const Eigen::Vector3d c = s.bodies.at(0).pos;
    const bool inside = c.x() > kTarget.x() && c.x() < kTarget.x() + kHalf.x() &&
                        c.y() > kTarget.y() && c.y() < kTarget.y() + kHalf.y() && c.z() > 0 &&
                        c.z() < kWallHeight;
    return inside && (s.tool.translation() - c).norm() > 0.0424;
  }
 private:
  static void add_bin(SimWorld& w, const Eigen::Vector2d& at, bool divided) {
    const double t = kFloor, hz = kWallHeight;
    w.add_box({2 * kHalf.x(), 2 * kHalf.y(), t}, pose({at.x(), at.y(), t / 2}), 0, kSteel, 0.8);
    for (int side = -1; side <= 1; side += 2) {
      w.add_box({kWall, 2 * kHalf.y(), hz},
                pose({at.x() + side * (kHalf.x() - kWall / 2), at.y(), hz / 2}), 0, kSteel);
      w.add_box({2 * kHalf.x(), kWall, hz},
                pose({at.x(), at.y() + side * (kHalf.y() - kWall / 2), hz / 2}), 0, kSteel);
    }
    if (!divided) return;
    w.add_box({kWall, 2 * kHalf.y(), hz}, pose({at.x(), at.y(), hz / 2}), 0, kSteel);
    w.add_box({2 * kHalf.x(), kWall, hz}, pose({at.x(), at.y(), hz / 2}), 0, kSteel);
  }
  static inline const Eigen::Vector2d kSource{0.6, -0.15}, kTarget{0.6, 0.38};
  static inline const Eigen::Vector2d kHalf{0.195, 0.245};  // bin half extents
  static constexpr double kWall = 0.01, kWallHeight = 0.1, kFloor = 0.02;
  static constexpr double kRadius = 0.028, kHeight = 0.1;  // can
  static constexpr double kInset = 0.045, kReach = 0.88;
  int can_ = -1;
  Eigen::Vector3d drop_ = Eigen::Vector3d::Zero();
};

Part cylinder_part(double r, double h, const Eigen::Isometry3d& at, const Eigen::Vector4f& c) {
  Part p;
  p.shape.kind = Primitive::kCylinder;
  p.shape.size = Eigen::Vector3d(r, r, h);
  p.shape.origin = at;
  p.shape.rgba = c;
  return p;
}

// robosuite's Door (door_lock.xml, use_latch): a panel on a vertical hinge beside the robot,
// opened toward the robot's centre line by pulling; a lever handle on the panel's open side
// must be turned past 1.16 rad either way (66 deg, where robosuite's latch tip clears its post)
// before the door moves more than 0.025 rad; the lever springs back (1 N m/rad). Success: hinge
// angle > 0.3 rad. Placement as robosuite samples it: the door's root within +-1 cm and turned
// by [-0.25, 0] rad. Door frame H: origin on the hinge axis at table height, x from the hinge
// to the free edge, y the panel normal on the opening side, z up.
class Door : public Task {
 public:
  const char* name() const override { return "door"; }
  int max_steps() const override { return 80; }
  Eigen::Vector3d home() const override { return {0.45, -0.1, 0.25}; }
  Camera front_view() const override {
    Camera c;
    c.eye = Eigen::Vector3d(1.2, 0.2, 0.9);
    c.target = Eigen::Vector3d(0.35, -0.2, 0.15);
    c.fovy_deg = 45;
    return c;
  }
  void build(SimWorld& w, std::mt19937_64& rng) override {
    const Eigen::Vector3d root(0.44 + uniform(rng, -0.01, 0.01), -0.35 + uniform(rng, -0.01, 0.01),
                               0.0);
    const double turn = uniform(rng, -0.25, 0.0);
    const Eigen::Matrix3d r = Eigen::AngleAxisd(turn, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    ArticulatedSpec d;
    d.joint_frame = pose(root + r * Eigen::Vector3d(-0.335, 0, 0), turn);
    d.revolute = true;
    d.axis = Eigen::Vector3d::UnitZ();
    d.lower = 0;
    d.upper = 0.4;
    d.link_mass = 2.0;
    d.damping = 0.1;
    d.friction = 0;
    d.link_parts = {box_part({0.44, 0.04, 0.473}, {0.255, 0, 0.2415}, kWood)};
    const Eigen::Isometry3d vertical = pose({0, 0, 0.25});
    d.base_parts = {cylinder_part(0.03, 0.5, vertical, kSteel),
                    cylinder_part(0.03, 0.5, pose({0.51, 0, 0.25}), kSteel)};
    HandleSpec h;
    Eigen::Isometry3d hub = pose(kPivot + Eigen::Vector3d(0, 0.065, 0));
    hub.linear() = Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
    h.parts = {cylinder_part(0.02, 0.09, hub, kSteel),
               box_part({0.15, 0.03, 0.04}, kPivot + Eigen::Vector3d(-0.075, kLeverOut, 0), kSteel)};
    h.pivot = kPivot;
    h.axis = -Eigen::Vector3d::UnitY();
    h.lower = -1.57;
    h.upper = 1.57;
    h.mass = 0.1;
    h.damping = 0.01;
    h.friction = 0.1;
    h.stiffness = 1.0;
    d.handle = h;
    d.latch = LatchSpec{1.16, 0.025};
    door_ = w.add_articulated(d);
  }
  void fill(const SimWorld& w, TaskState* s) const override {
    const Eigen::Isometry3d panel = w.articulated_link_pose(door_, 0);
    s->goal = w.articulated_link_pose(door_, 1) * kGrasp;
    s->goal_normal = panel.linear() * Eigen::Vector3d::UnitY();
    s->handle_pivot = panel * kPivot;
    s->joint = w.joint_pos(door_, 0);
    s->handle = w.joint_pos(door_, 1);
    s->latched = w.latched(door_);
  }
  bool success(const TaskState& s) const override { return s.joint > 0.3; }
 private:
  // The handle's pivot (on the panel's centre plane) and the grasp point on its lever (0.10 m
  // from the pivot), in H. The lever's centre line stands kLeverOut off the centre plane:
  // robosuite's 0.10 plus 1 cm, so that the open hand's panel-side finger fits between panel
  // and lever with the palm clear of the panel (docs/DECISIONS.md, "Door demos as the authors
  // make them").
  static constexpr double kLeverOut = 0.11;
  static inline const Eigen::Vector3d kPivot{0.43, 0.0, 0.163};
  static inline const Eigen::Vector3d kGrasp{0.33, kLeverOut, 0.163};
  int door_ = -1;
};

// A hinged panel without handle or latch, opened away from the robot by pushing near its free
// edge (the door of the first builds; easier than robosuite's).
class DoorPush : public Task {
 public:
  const char* name() const override { return "door_push"; }
  int max_steps() const override { return 80; }
  Eigen::Vector3d home() const override { return {0.45, 0.0, 0.18}; }
  void build(SimWorld& w, std::mt19937_64& rng) override {
    ArticulatedSpec d;
    const double y_hinge = -0.13 + uniform(rng, -0.03, 0.03);
    d.joint_frame = pose({0.62, y_hinge, 0.0});
    d.revolute = true;
    d.axis = -Eigen::Vector3d::UnitZ();
    d.lower = 0;
    d.upper = 1.3;
    d.link_mass = 1.0;
    d.damping = 0.5;
    d.friction = 0.2;
    d.link_parts = {box_part({0.02, 0.22, 0.22}, {0.01, 0.112, 0.12}, kWood),
                    box_part({0.015, 0.02, 0.02}, {-0.005, 0.2, 0.12}, kDarkWood)};
    d.base_parts = {box_part({0.03, 0.03, 0.25}, {0.01, -0.02, 0.125}, kSteel),
                    box_part({0.03, 0.03, 0.25}, {0.01, 0.245, 0.125}, kSteel)};
    door_ = w.add_articulated(d);
  }
  void fill(const SimWorld& w, TaskState* s) const override {
    const Eigen::Isometry3d link = w.articulated_link_pose(door_);
    s->goal = link * Eigen::Vector3d(0.0, 0.165, 0.12);
    s->goal_normal = link.linear() * Eigen::Vector3d::UnitX();
    s->joint = w.joint_pos(door_);
  }
  bool success(const TaskState& s) const override { return s.joint > 0.35; }
 private:
  int door_ = -1;
};

// Drawer on a prismatic joint in a cabinet; opened by pulling its handle bar toward the robot.
class Drawer : public Task {
 public:
  const char* name() const override { return "drawer"; }
  int max_steps() const override { return 30; }
  Eigen::Vector3d home() const override { return {0.54, 0.0, 0.15}; }
  void build(SimWorld& w, std::mt19937_64& rng) override {
    ArticulatedSpec d;
    const double y = uniform(rng, -0.03, 0.03);
    d.joint_frame = pose({0.60, y, 0.0});
    d.revolute = false;
    d.axis = -Eigen::Vector3d::UnitX();
    d.lower = 0;
    d.upper = 0.18;
    d.link_mass = 0.5;
    d.damping = 5;
    d.friction = 0.5;
    d.link_parts = {box_part({0.22, 0.26, 0.08}, {0.11, 0, 0.06}, kWood),
                    box_part({0.04, 0.015, 0.015}, {-0.02, 0.05, 0.08}, kDarkWood),
                    box_part({0.04, 0.015, 0.015}, {-0.02, -0.05, 0.08}, kDarkWood),
                    box_part({0.012, 0.14, 0.012}, {-0.046, 0, 0.08}, kDarkWood)};
    d.base_parts = {box_part({0.26, 0.32, 0.02}, {0.13, 0, 0.01}, kSteel),
                    box_part({0.26, 0.02, 0.105}, {0.13, 0.15, 0.0525}, kSteel),
                    box_part({0.26, 0.02, 0.105}, {0.13, -0.15, 0.0525}, kSteel),
                    box_part({0.02, 0.32, 0.105}, {0.25, 0, 0.0525}, kSteel)};
    drawer_ = w.add_articulated(d);
  }
  void fill(const SimWorld& w, TaskState* s) const override {
    s->goal = w.articulated_link_pose(drawer_) * Eigen::Vector3d(-0.046, 0, 0.08);
    s->joint = w.joint_pos(drawer_);
  }
  bool success(const TaskState& s) const override { return s.joint > 0.07; }
 private:
  int drawer_ = -1;
};

}  // namespace

void add_table(SimWorld& w) {
  w.add_box({1.2, 1.4, 0.05}, pose({0.45, 0, -0.025}), 0, Eigen::Vector4f(0.80f, 0.78f, 0.72f, 1.f),
            0.8);
}

std::unique_ptr<Task> make_task(const std::string& name) {
  if (name == "reach") return std::make_unique<Reach>();
  if (name == "lift") return std::make_unique<Lift>(LiftSpec{"lift", 0.56, {0.46, 0, 0.21}, true});
  if (name == "lift20") return std::make_unique<Lift>(LiftSpec{"lift20", 0.50, {0.5, 0, 0.15}, false});
  if (name == "stack") return std::make_unique<Stack>();
  if (name == "pickplace") return std::make_unique<PickPlace>();
  if (name == "door") return std::make_unique<Door>();
  if (name == "door_push") return std::make_unique<DoorPush>();
  if (name == "drawer") return std::make_unique<Drawer>();
  return nullptr;
}

}  // namespace lane
