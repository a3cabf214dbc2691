// Deterministic synthetic step records (images, actions, rewards derived from the key) for the
// tests, the test actor and the benchmark, so a receiver can check every byte. Pure, thread-safe.
#pragma once

#include <cstdint>

#include "lane/transition_t.hpp"
#include "replay/validate.h"

namespace lane::replay {

struct SyntheticEpisode {
  int steps = 50;          // records per episode (step 0 = reset observation .. steps-1)
  bool goal = false;       // last record terminal (goal, reward +100) instead of truncated
  bool demo = false;
};

uint8_t synthetic_pixel(int32_t actor, int64_t episode, int32_t step, size_t i);
float synthetic_action(int32_t step, int j);
// Record `step` of an episode; actor_epoch / record_seq are left 0 (the Outbox stamps them).
transition_t make_record(int32_t actor, int64_t episode, int32_t step, const SyntheticEpisode& e,
                         const RecordShape& shape);
// True when images/proprio of `images` are those make_record gives this key.
bool check_synthetic_images(const uint8_t* images, size_t bytes, int32_t actor, int64_t episode, int32_t step);

}  // namespace lane::replay
