#include "actor/step_response.h"

#include "actor/env.h"

namespace lane {

std::vector<AxisResponse> measure_step_response(EnvConfig cfg, uint64_t seed, int settle_steps,
                                               float command) {
  cfg.render = false;
  cfg.max_steps = settle_steps + 1;
  auto env = make_env(cfg);
  std::vector<AxisResponse> out;
  for (int axis = 0; axis < 3; ++axis) {
    for (float sign : {1.f, -1.f}) {
      env->reset(seed);
      const double p0 = env->true_state().tool.translation()[axis];
      const double commanded = sign * command * cfg.max_translation;
      AxisResponse r;
      r.axis = axis;
      r.sign = sign;
      Action a{};
      a[size_t(axis)] = sign * command;
      env->step(a);
      r.own_step = (env->true_state().tool.translation()[axis] - p0) / commanded;
      a[size_t(axis)] = 0;
      for (int k = 0; k < settle_steps; ++k) env->step(a);
      r.total = (env->true_state().tool.translation()[axis] - p0) / commanded;
      out.push_back(r);
    }
  }
  return out;
}

}  // namespace lane
