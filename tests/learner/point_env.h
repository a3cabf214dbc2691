// The learner tests' tiny continuous task from state: a 2-D point in [-1, 1]^2 reaching a random
// goal (radius 0.2) in at most 30 steps of 0.15 x action; r_done at the goal (terminal), else
// r_live; and its scripted demonstrator. Deterministic given the seed; not thread-safe.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>

namespace lane::learner::testing {

struct Step {
  float s[4], a[2], s2[4], r;
  bool terminal, truncated, demo;
};

class PointEnv {
 public:
  static constexpr int kMaxSteps = 30;
  static constexpr float kGoalRadius = 0.2f;
  explicit PointEnv(uint32_t seed, float r_live = -1.f, float r_done = 100.f)
      : rng_(seed), r_live_(r_live), r_done_(r_done) {}
  void reset() {
    std::uniform_real_distribution<float> u(-1.f, 1.f);
    p_[0] = u(rng_), p_[1] = u(rng_), g_[0] = u(rng_), g_[1] = u(rng_);
    t_ = 0;
  }
  void obs(float* s) const { s[0] = p_[0], s[1] = p_[1], s[2] = g_[0], s[3] = g_[1]; }
  // Returns the stored transition; r = r_done at the goal (terminal) else r_live.
  Step step(const float* a, bool demo) {
    Step st;
    obs(st.s);
    for (int i = 0; i < 2; ++i) {
      st.a[i] = std::clamp(a[i], -1.f, 1.f);
      p_[i] = std::clamp(p_[i] + 0.15f * st.a[i], -1.f, 1.f);
    }
    ++t_;
    obs(st.s2);
    st.terminal = std::hypot(p_[0] - g_[0], p_[1] - g_[1]) < kGoalRadius;
    st.truncated = !st.terminal && t_ >= kMaxSteps;
    st.r = st.terminal ? r_done_ : r_live_;
    st.demo = demo;
    return st;
  }
  void scripted(float* a) const {
    for (int i = 0; i < 2; ++i) a[i] = std::clamp((g_[i] - p_[i]) / 0.15f, -1.f, 1.f);
  }
  bool done(const Step& s) const { return s.terminal || s.truncated; }

 private:
  std::mt19937 rng_;
  float r_live_, r_done_;
  float p_[2], g_[2];
  int t_ = 0;
};

}  // namespace lane::learner::testing
