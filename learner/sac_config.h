// Hyper-parameters of the SAC learner (DESIGN.md section 2, paper 7.9/7.10) and their registration
// as `learner.*` config keys. Plain value type; registration is not thread-safe (like Config).
#pragma once

#include <cstdint>
#include <string>

#include "core/config.h"
#include "core/policy/policy.h"

namespace lane::learner {

struct SacConfig {
  PolicySpec spec;                  // encoder/actor shapes (hidden: 256 default, paper 1024)
  int batch_size = 128;
  float gamma = 0.99f;
  float critic_tau = 0.01f;         // Polyak rate of the target critic heads
  float encoder_tau = 0.05f;        // ... and of the target encoder
  bool target_encoder = true;       // target critics read o' through the target encoder (RAD);
                                    // false: the online encoder's detached features (DrQ-v2)
  int actor_every = 2;              // actor + temperature update period (updates)
  int target_every = 2;             // target network update period (updates)
  float critic_lr = 1e-3f, actor_lr = 1e-3f;
  float alpha_lr = 1e-4f, alpha_beta1 = 0.5f;  // DrQ's temperature optimizer
  float init_temperature = 0.1f;
  float target_entropy = 0;         // 0: -|A| (SAC default)
  bool critic_layernorm = false;    // LayerNorm in the critics' hidden layers (RLPD)
  bool value_clip = true;           // clip y to [r_live/(1-gamma), r_done] (paper 4.4)
  float r_live = -1.f, r_done = 100.f;
  bool augment = true;              // DrQ random shift of o and o' on every batch
  int aug_pad = 4;
  float bc_lr = 1e-3f;              // MoDem BC pretraining (encoder + actor)
  uint64_t seed = 1;

  float q_low() const { return r_live / (1.f - gamma); }  // paper Eq. after 4.4: r_live/(1-gamma) <= Q
  float q_high() const { return r_done; }                  // Q <= r_done
  float entropy_target() const { return target_entropy != 0 ? target_entropy : -float(spec.action_dim); }
};

// Registers learner.* keys bound to c (defaults = c's current values). `seed` is bound as int64.
// learner.* keys, plus the run facts it borrows (env.image_size, env.render, env.r_live,
// env.r_done, run.seed). Call finish_sac_config after loading to derive the spec's camera shape.
void register_sac_config(Config& cfg, SacConfig& c, int64_t* seed, bool* render);
void finish_sac_config(SacConfig& c, bool render);

}  // namespace lane::learner
