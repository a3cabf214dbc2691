// Demo tuples in a batch of B at demo fraction p_d: the paper's "at least p_d" (LaNE section 4.4),
// ceil(B p_d) (a tiny epsilon so that 128 * 0.25 stays 32 and float 0.2 does not round up twice).
// Shared by the replay, which draws them, and the learner, which checks them. Thread-safe.
#pragma once

#include <cmath>

namespace lane {

inline int demo_count(int batch, double p_d) {
  if (p_d <= 0) return 0;
  if (p_d >= 1) return batch;
  return static_cast<int>(std::ceil(batch * p_d - 1e-6));
}

}  // namespace lane
