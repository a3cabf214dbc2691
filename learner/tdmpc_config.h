// Hyper-parameters of the TD-MPC / MoDem learner (MoDem appendix B, its published cfgs) and their
// registration as `tdmpc.*` config keys. What TD-MPC shares with SAC is not registered twice: the
// observation spec (cameras, image size, proprio, actions, conv filters: learner.* / env.*), the
// batch size (learner.batch_size, in windows), gamma, the random shift and the seed come from the
// SacConfig in finish_tdmpc_config. Plain value type; registration is not thread-safe.
#pragma once

#include <cstdint>

#include "core/config.h"
#include "core/policy/tdmpc_model.h"
#include "learner/sac_config.h"
#include "learner/tdmpc_losses.h"

namespace lane::learner {

struct TdmpcConfig {
  TdmpcSpec spec;
  int batch_size = 256;       // sequences per update (MoDem 256)
  int horizon = 5;            // H: steps per sequence (MoDem 5)
  float gamma = 0.99f;
  float lr = 3e-4f;           // model, pi and BC Adam (MoDem 3e-4)
  float grad_clip = 10.f;     // global gradient norm (TD-MPC 10)
  TdmpcCoefs<float> coefs;    // c_cons 2, c_rew 0.5, c_val 0.1, rho 0.5, clamp 1e4
  float tau = 0.01f;          // EMA rate of the target model
  int update_freq = 2;        // EMA every this many updates
  float min_std = 0.05f;      // policy noise in the TD target and the policy loss
  bool augment = true;
  int aug_pad = 4;            // random shift in pixels (MoDem: 10 at 224 px, the same ratio as 4 at 84)
  uint64_t seed = 1;
};

// Registers tdmpc.* keys bound to c (defaults = c's current values).
void register_tdmpc_config(Config& cfg, TdmpcConfig& c);
// After loading (and finish_sac_config): the shared settings taken from sac.
void finish_tdmpc_config(TdmpcConfig& c, const SacConfig& sac);

}  // namespace lane::learner
