// What a planning actor runs (MoDem appendix B, "Planning"; its seeding phase): a TD-MPC model
// loaded from LNTM bytes (core/policy/tdmpc_model.h), which encodes an observation to z = h(s) and either
// plans an action with MPPI over the latent model (act) or returns the policy's pi(z) with noise
// (act_policy: MoDem's phase-2 seeding with the BC policy, no planning). Owns its model, planner
// (and so the warm start between calls) and scratch; single-threaded; movable; once the first
// call has sized the buffers, it does not allocate in its own code per call.
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <vector>

#include "core/policy/mppi.h"
#include "core/policy/tdmpc_model.h"

namespace lane {

// Per-call planning settings (the learner's schedule, sent with the model or set by the actor).
struct PlanOptions {
  int horizon = 5;        // steps planned, 1..MppiOptions::horizon (TD-MPC grows it in training)
  float min_std = 0.05f;  // lower clamp of the refit std and the policy proposals' noise
  bool explore = true;    // add std noise to the executed action (training); false to evaluate
};

class TdmpcPolicy {
 public:
  // Throws nn::FormatError on bad bytes (decode_tdmpc_model), std::invalid_argument on bad
  // planner options. value_std: pi's noise inside the terminal value (TdmpcPlanningModel).
  static TdmpcPolicy from_bytes(const uint8_t* data, size_t size, const MppiOptions& planner = {},
                                float value_std = 0.05f);
  static TdmpcPolicy from_bytes(const std::vector<uint8_t>& b, const MppiOptions& planner = {},
                                float value_std = 0.05f) {
    return from_bytes(b.data(), b.size(), planner, value_std);
  }
  // From a model already in memory (tests, a learner evaluating in process).
  TdmpcPolicy(TdmpcModel<float>&& model, const MppiOptions& planner, float value_std = 0.05f);

  const TdmpcSpec& spec() const { return model_->spec(); }
  TdmpcModel<float>& model() { return *model_; }
  const MppiPlanner& planner() const { return planner_; }

  // images: spec().obs.image_bytes() bytes camera-major as transition_t (ignored from state);
  // proprio: proprio_dim floats (may be null when 0). Writes action_dim floats in [-1, 1] (a
  // non-finite one as 0). first_step: a new episode (no warm start from the previous plan).
  // Throws std::invalid_argument on options the planner refuses (horizon, min_std).
  void act(const uint8_t* images, const float* proprio, const PlanOptions& o, bool first_step, std::mt19937& rng,
           float* action);
  // a = pi(z) when noise_std == 0, else pi(z) + clamp(noise_std N(0, I), -0.3, 0.3) clamped to
  // (-1, 1) (TD-MPC's pi(z, std)); no planning, and the planner's warm start is left alone.
  void act_policy(const uint8_t* images, const float* proprio, float noise_std, std::mt19937& rng, float* action);
  // z = h(s) of the last act / act_policy call (latent_dim, 1).
  const nn::Matf& latent() const { return z_; }

 private:
  void encode(const uint8_t* images, const float* proprio);

  std::unique_ptr<TdmpcModel<float>> model_;     // on the heap: planning_ keeps a reference to it
  std::unique_ptr<TdmpcPlanningModel> planning_;
  MppiPlanner planner_;
  TdmpcModel<float>::EncodeWs enc_ws_;
  std::vector<uint8_t> stacked_;
  nn::Matf pixels_, proprio_, z_, a_;
};

}  // namespace lane
