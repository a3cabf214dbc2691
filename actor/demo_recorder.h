// Builds lane::transition_t step records from env steps (the replay's format: step 0 = reset
// observation, record k = observation reached by action k) and records scripted
// demonstrations into a RecordDb. Not thread-safe.
#pragma once

#include <cstdint>
#include <string>

#include "actor/env.h"
#include "lane/transition_t.hpp"

namespace lane {

struct RecordMeta {
  int32_t actor_id = -1;
  int64_t actor_epoch = 0;
  int64_t episode_id = 0;
  int32_t policy_version = -1;
  bool is_demo = true;
  std::string sender = "lane-env";
};

// step 0: obs = reset observation, result = nullptr.
transition_t make_record(const RecordMeta& m, const std::string& task, int32_t step,
                         int64_t record_seq, const Observation& obs, const Action* action,
                         const StepResult* result);

struct DemoSummary {
  int episodes = 0;
  int successes = 0;
  int64_t records = 0;
};

// Runs `n` scripted episodes (seeds seed, seed+1, ...) and inserts every record; only
// successful episodes are kept when `successful_only`. Throws on storage errors.
DemoSummary record_demos(Env& env, const std::string& db_path, int n, uint64_t seed,
                         bool successful_only = true);

}  // namespace lane
