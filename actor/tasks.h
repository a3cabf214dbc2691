// The six manipulation tasks: scene construction (seeded), true-state extraction and the
// success test. Stateless apart from body ids filled by build(); one Task per Env.
#pragma once

#include <memory>
#include <random>
#include <string>

#include "actor/drawable.h"
#include "actor/sim_world.h"
#include "controller/task_state.h"

namespace lane {

class Task {
 public:
  virtual ~Task() = default;
  virtual const char* name() const = 0;
  virtual int max_steps() const = 0;
  // Tool position at reset (the tool points down, fingers along world y).
  virtual Eigen::Vector3d home() const = 0;
  virtual void build(SimWorld& w, std::mt19937_64& rng) = 0;
  virtual void fill(const SimWorld& w, TaskState* s) const = 0;  // bodies, goal, joint
  virtual bool success(const TaskState& s) const = 0;
  // The box the tool's target is clamped to (robot base frame): the table's working area, or what
  // the task needs beyond it (pickplace: the target bin's far compartments).
  struct Box {
    Eigen::Vector3d lo, hi;
  };
  virtual Box workspace() const { return {{0.2, -0.45, 0.003}, {0.85, 0.45, 0.5}}; }
  // The front camera (the wrist camera rides on the hand).
  virtual Camera front_view() const {
    Camera c;
    c.eye = Eigen::Vector3d(0.98, 0.32, 0.40);
    c.target = Eigen::Vector3d(0.5, 0.0, 0.08);
    c.fovy_deg = 42;
    return c;
  }
};

// nullptr for an unknown name.
std::unique_ptr<Task> make_task(const std::string& name);

// Table top at z = 0 (the robot base stands on it).
void add_table(SimWorld& w);

}  // namespace lane
