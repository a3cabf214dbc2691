// Non-learning policies for tools and tests: zero, uniform random (seeded local engine) and the
// scripted demonstrator (privileged true state). One EnvPolicy per episode stream; not thread-safe.
#pragma once

#include <memory>
#include <random>
#include <string>

#include "actor/env.h"
#include "controller/demonstrator.h"

namespace lane {

class EnvPolicy {
 public:
  virtual ~EnvPolicy() = default;
  virtual void reset(uint64_t seed) = 0;
  virtual Action act(const Env& env, const Observation& obs) = 0;
};

// "zero" | "random" | "scripted"; throws std::invalid_argument otherwise.
std::unique_ptr<EnvPolicy> make_env_policy(const std::string& name, const std::string& task);

// The scripted demonstrator acting on the env's true state.
Action scripted_act(Demonstrator& demo, const Env& env);

}  // namespace lane
