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

class Lift : public Task {
 public:
  const char* name() const override { return "lift"; }
  int max_steps() const override { return 40; }
  Eigen::Vector3d home() const override { return {0.5, 0.0, 0.15}; }
  void build(SimWorld& w, std::mt19937_64& rng) override {
    const double s = uniform(rng, 0.04, 0.044);
    const double x = 0.5 + uniform(rng, -0.03, 0.03), y = uniform(rng, -0.03, 0.03);
    const double yaw = uniform(rng, -kPi / 4, kPi / 4);
    cube_ = w.add_box(Eigen::Vector3d::Constant(s), pose({x, y, s / 2}, yaw), 0.1, kRed);
    z0_ = s / 2;
  }
  void fill(const SimWorld& w, TaskState* s) const override { s->bodies = {w.body(cube_)}; }
  bool success(const TaskState& s) const override {
    return s.bodies.at(0).pos.z() > z0_ + 0.04;
  }
 private:
  int cube_ = -1;
  double z0_ = 0.02;
};

class Stack : public Task {
 public:
  const char* name() const override { return "stack"; }
  int max_steps() const override { return 80; }
  Eigen::Vector3d home() const override { return {0.5, 0.0, 0.2}; }
  void build(SimWorld& w, std::mt19937_64& rng) override {
    const double xa = 0.5 + uniform(rng, -0.02, 0.02), ya = -0.1 + uniform(rng, -0.02, 0.02);
    const double xb = 0.5 + uniform(rng, -0.02, 0.02), yb = 0.1 + uniform(rng, -0.02, 0.02);
    const double yaw_a = uniform(rng, -0.4, 0.4), yaw_b = uniform(rng, -0.4, 0.4);
    a_ = w.add_box(Eigen::Vector3d::Constant(0.04), pose({xa, ya, 0.02}, yaw_a), 0.1, kRed);
    b_ = w.add_box(Eigen::Vector3d::Constant(0.05), pose({xb, yb, 0.025}, yaw_b), 0.3, kGreen);
  }
  void fill(const SimWorld& w, TaskState* s) const override {
    s->bodies = {w.body(a_), w.body(b_)};
  }
  bool success(const TaskState& s) const override {
    const BodyState& a = s.bodies.at(0);
    const BodyState& b = s.bodies.at(1);
    const double dz = a.pos.z() - b.pos.z() - 0.5 * (a.size.z() + b.size.z());
    return (a.pos - b.pos).head<2>().norm() < 0.02 && std::abs(dz) < 0.01 &&
           s.gripper_width > a.size.x() + 0.006;
  }
 private:
  int a_ = -1, b_ = -1;
};

class PickPlace : public Task {
 public:
  const char* name() const override { return "pickplace"; }
  int max_steps() const override { return 120; }
  Eigen::Vector3d home() const override { return {0.5, 0.0, 0.22}; }
  void build(SimWorld& w, std::mt19937_64& rng) override {
    const double x = 0.5 + uniform(rng, -0.03, 0.03), y = -0.12 + uniform(rng, -0.03, 0.03);
    can_ = w.add_cylinder(0.028, 0.09, pose({x, y, 0.045}), 0.15, kYellow);
    const double bx = 0.5, by = 0.14, half = 0.09, wall = 0.01, height = 0.06;
    w.add_box({2 * half, 2 * half, wall}, pose({bx, by, wall / 2}), 0, kSteel);
    for (int s = -1; s <= 1; s += 2) {
      w.add_box({wall, 2 * half, height}, pose({bx + s * (half - wall / 2), by, height / 2}), 0,
                kSteel);
      w.add_box({2 * half, wall, height}, pose({bx, by + s * (half - wall / 2), height / 2}), 0,
                kSteel);
    }
    bin_ = {bx, by, wall};
  }
  void fill(const SimWorld& w, TaskState* s) const override {
    s->bodies = {w.body(can_)};
    s->goal = bin_;
  }
  bool success(const TaskState& s) const override {
    const BodyState& c = s.bodies.at(0);
    const Eigen::Vector3d d = c.pos - s.goal;
    return std::abs(d.x()) < 0.06 && std::abs(d.y()) < 0.06 && c.pos.z() < s.goal.z() + 0.065 &&
           s.gripper_width > 2 * c.size.x() + 0.006;
  }
 private:
  int can_ = -1;
  Eigen::Vector3d bin_ = Eigen::Vector3d::Zero();
};

// Door hinged on a vertical axis; it opens away from the robot when pushed near its free edge.
class Door : public Task {
 public:
  const char* name() const override { return "door"; }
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
  if (name == "lift") return std::make_unique<Lift>();
  if (name == "stack") return std::make_unique<Stack>();
  if (name == "pickplace") return std::make_unique<PickPlace>();
  if (name == "door") return std::make_unique<Door>();
  if (name == "drawer") return std::make_unique<Drawer>();
  return nullptr;
}

}  // namespace lane
