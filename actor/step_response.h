// How far the tool follows one policy step: from rest, command a translation (`command` of the
// full range, in (0, 1]) along one world axis for a single step, then hold (zero actions), and
// measure the displacement along that axis. `own_step` is the fraction of the commanded displacement reached by the end of the
// commanded step; `total` the fraction reached once the arm has settled. With own_step well below
// total, the tool is still moving when the next observation is taken: a one-frame policy cannot
// see that motion (the reason reach runs at 5 Hz, docs/RESULTS.md).
#pragma once

#include <vector>

#include "actor/env_config.h"

namespace lane {

struct AxisResponse {
  int axis = 0;       // 0 x, 1 y, 2 z (world)
  float sign = 1;     // direction of the command
  double own_step = 0;
  double total = 0;
};

// One result per axis and sign (6), each from a fresh reset(seed). Throws EnvError as make_env.
std::vector<AxisResponse> measure_step_response(EnvConfig cfg, uint64_t seed = 0,
                                               int settle_steps = 5, float command = 1);

}  // namespace lane
