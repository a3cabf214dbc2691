// The SAC losses of LaNE's learner as plain functions of the numbers they combine (DESIGN.md 2,
// SAC Eq. 5-9, DrQ's temperature loss), so each is tested on values a person can check by hand
// (tests/learner/sac_losses_test.cc) and a faster update cannot silently change the maths. Pure.
#pragma once

#include "core/nn/tensor.h"

namespace lane::learner {

// TD target of one tuple: y = r + gamma * not_done * (min(q1', q2') - T log pi(a'|o')), a' ~ pi(o').
// With clip, y is clamped to [lo, hi] (paper 4.4: r_live/(1-gamma) <= Q <= r_done) and *clipped
// says whether that changed it.
struct ValueClip {
  bool on = false;
  float lo = 0, hi = 0;
};
float td_target(float reward, float not_done, float q1_next, float q2_next, float logp_next, float temperature,
                float gamma, const ValueClip& clip, bool* clipped);

// Actor loss mean_i (T log pi(a_i|h_i) - min(Q1, Q2)(h_i, a_i)) over the n columns; d_q1 / d_q2
// (1 x n) get its gradient with respect to each critic's output: -1/n where that critic is the
// smaller one (Q1 on ties), 0 elsewhere.
float actor_loss(const nn::Matf& q1, const nn::Matf& q2, const nn::Matf& logp, float temperature, nn::Matf& d_q1,
                 nn::Matf& d_q2);

// Temperature loss mean(T (-log pi - H_target)) = T (entropy - H_target), entropy = -mean log pi
// with log pi held fixed; with T = exp(log T) this is also its gradient with respect to log T.
float temperature_loss(float temperature, float entropy, float target_entropy);

}  // namespace lane::learner
