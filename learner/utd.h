// Update-to-data control: the learner may run at most `utd` updates per online env step the
// replay has stitched (paper 7.9: one update per env step), counted over the run's lifetime so a
// restart neither replays a backlog nor over-fits the first batches. Pure value type.
#pragma once

#include <cstdint>

namespace lane::learner {

struct UtdGate {
  double utd = 1.0;              // 0: unlimited (benchmarks)
  int64_t learning_starts = 0;   // env steps before the first update (MoDem seeding phase)

  // Updates allowed in total once the replay holds `env_steps` online steps.
  int64_t budget(int64_t env_steps) const {
    if (utd <= 0) return INT64_MAX;
    int64_t steps = env_steps - learning_starts;
    return steps <= 0 ? 0 : int64_t(utd * double(steps));
  }
  bool allows(int64_t updates_done, int64_t env_steps) const { return updates_done < budget(env_steps); }
};

}  // namespace lane::learner
