// Helpers of the learner tests: small specs and hand-made replay batches.
#pragma once

#include <random>

#include "core/bus/batch_codec.h"
#include "learner/sac_config.h"

namespace lane::learner::testing {

inline SacConfig state_config(int state_dim, int action_dim, int hidden = 64) {
  SacConfig c;
  c.spec.n_cameras = 0;
  c.spec.proprio_dim = state_dim;
  c.spec.action_dim = action_dim;
  c.spec.hidden = hidden;
  return c;
}

inline SacConfig pixel_config() {
  SacConfig c;
  c.spec.n_cameras = 2;
  c.spec.height = 16;
  c.spec.width = 16;
  c.spec.strides = {2, 1};
  c.spec.filters = 8;
  c.spec.feature_dim = 8;
  c.spec.hidden = 32;
  c.spec.action_dim = 3;
  c.spec.proprio_dim = 2;
  c.batch_size = 16;
  c.aug_pad = 2;
  return c;
}

// A random batch with the spec's shapes (rewards r_live, nothing terminal).
inline Batch random_batch(const PolicySpec& s, int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  Batch b;
  b.n_cameras = s.n_cameras;
  b.height = s.pixels() ? s.height : 0;
  b.width = s.pixels() ? s.width : 0;
  b.action_dim = s.action_dim;
  b.proprio_dim = s.proprio_dim;
  b.resize(size_t(n));
  for (auto& p : b.obs) p = uint8_t(rng() & 255);
  for (auto& p : b.next_obs) p = uint8_t(rng() & 255);
  for (auto& v : b.proprio) v = u(rng);
  for (auto& v : b.next_proprio) v = u(rng);
  for (auto& v : b.actions) v = u(rng);
  for (int i = 0; i < n; ++i) {
    b.ids[size_t(i)] = i + 1;
    b.reward[size_t(i)] = -1.f;
    b.reward_dense[size_t(i)] = -1.f;
    b.weights[size_t(i)] = 1.f;
  }
  return b;
}

}  // namespace lane::learner::testing
