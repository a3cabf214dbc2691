// Helpers of the replay tests: a fresh database path per test and small synthetic records.
#pragma once

#include <stdlib.h>

#include <string>

#include "replay/options.h"
#include "replay/synthetic.h"

namespace lane::replay::testing {

inline std::string fresh_db() {
  char tmpl[] = "/tmp/lane-replay-test-XXXXXX";
  const char* d = mkdtemp(tmpl);
  return std::string(d ? d : "/tmp") + "/lane.db";
}

// 2 cameras of 4x4 pixels, action 3, proprio 2: small enough to check by hand.
inline RecordShape small_shape() {
  RecordShape s;
  s.n_cameras = 2;
  s.height = 4;
  s.width = 4;
  s.action_dim = 3;
  s.proprio_dim = 2;
  return s;
}

inline ReplayOptions small_options(const std::string& path) {
  ReplayOptions o;
  o.db_path = path;
  RecordShape s = small_shape();
  o.n_cameras = s.n_cameras;
  o.height = s.height;
  o.width = s.width;
  o.action_dim = s.action_dim;
  o.proprio_dim = s.proprio_dim;
  return o;
}

// Record `step` of an episode with seq/epoch set as an actor's Outbox would.
inline transition_t rec(int32_t actor, int64_t episode, int32_t step, int steps = 5, bool demo = false,
                        int64_t seq = -1, int64_t epoch = 1) {
  SyntheticEpisode e{steps, false, demo};
  transition_t r = make_record(actor, episode, step, e, small_shape());
  r.actor_epoch = epoch;
  r.record_seq = seq >= 0 ? seq : episode * steps + step;
  return r;
}

}  // namespace lane::replay::testing
