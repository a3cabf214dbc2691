// Scripted, state-based demonstrators (one per task): small phase machines over TaskState that
// output policy actions in [-1,1]^7. Used to record demonstrations and in tests. One instance
// per episode stream (holds its phase); not thread-safe.
#pragma once

#include <memory>
#include <string>

#include "controller/action_map.h"
#include "controller/task_state.h"

namespace lane {

class Demonstrator {
 public:
  virtual ~Demonstrator() = default;
  virtual void reset() = 0;  // call at every episode start
  virtual Action act(const TaskState& s) = 0;
};

// The task's demonstrator, or with `style` another one for it ("grasp_roll" for door: the first
// builds' grasp-and-roll demos). Throws std::invalid_argument for an unknown task or style.
std::unique_ptr<Demonstrator> make_demonstrator(const std::string& task, const ActionLimits& lim = {},
                                                const std::string& style = "");

}  // namespace lane
