// SAC with the learner's own code (agent + batch conversion) on a tiny continuous task from
// state: a 2-D point reaching a random goal, in-process, with a few scripted demos mixed into
// every batch at p_d as the replay does.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <deque>

#include "core/demo_count.h"
#include "core/nn/optim.h"
#include "core/policy/policy.h"
#include "learner/sac_agent.h"
#include "point_env.h"
#include "test_util.h"

namespace lane::learner {
namespace {

using testing::PointEnv;
using testing::Step;

// Demos never evicted; online FIFO; every batch holds demo_count(B, p_d) demos.
class TinyReplay {
 public:
  TinyReplay(float p_d, uint32_t seed) : p_d_(p_d), rng_(seed) {}
  void add(const Step& s) {
    if (s.demo) {
      demos_.push_back(s);
    } else {
      online_.push_back(s);
      if (online_.size() > 100000) online_.pop_front();
    }
  }
  Batch sample(int n) {
    Batch b;
    b.action_dim = 2;
    b.proprio_dim = 4;
    b.demo_fraction = p_d_;
    b.resize(size_t(n));
    const int n_demo = demo_count(n, p_d_);
    for (int i = 0; i < n; ++i) {
      const bool demo = i < n_demo;
      const size_t m = demo ? demos_.size() : online_.size();
      const size_t k = std::uniform_int_distribution<size_t>(0, m - 1)(rng_);
      const Step& s = demo ? demos_[k] : online_[k];
      std::copy(s.s, s.s + 4, b.proprio.begin() + 4 * i);
      std::copy(s.s2, s.s2 + 4, b.next_proprio.begin() + 4 * i);
      std::copy(s.a, s.a + 2, b.actions.begin() + 2 * i);
      b.ids[size_t(i)] = i;
      b.reward[size_t(i)] = b.reward_dense[size_t(i)] = s.r;
      b.terminal[size_t(i)] = s.terminal;
      b.truncated[size_t(i)] = s.truncated;
      b.is_demo[size_t(i)] = s.demo;
      b.weights[size_t(i)] = 1.f;
    }
    return b;
  }

 private:
  float p_d_;
  std::mt19937 rng_;
  std::vector<Step> demos_;
  std::deque<Step> online_;
};

double success_rate(Policy& policy, int episodes, uint32_t seed) {
  PointEnv env(seed);
  std::mt19937 rng(seed);
  int ok = 0;
  for (int e = 0; e < episodes; ++e) {
    env.reset();
    for (;;) {
      float s[4], a[2];
      env.obs(s);
      policy.act(nullptr, s, true, rng, a);
      Step st = env.step(a, false);
      if (st.terminal) ++ok;
      if (env.done(st)) break;
    }
  }
  return double(ok) / episodes;
}

// Trains from scratch (300 random steps, then SAC at UTD 1 for `updates` updates) with agent seed
// 3 + k and environment seeds shifted by k; returns the policy's success over 50 fresh episodes.
double train_point_reach(uint32_t k, int updates, const SacConfig& base, int* short_batches) {
  SacConfig c = base;
  c.seed = 3 + k;
  SacAgent agent(c);
  const float p_d = 0.15f;
  TinyReplay replay(p_d, 11 + k);
  PointEnv demo_env(5 + k);
  for (int e = 0; e < 5; ++e) {  // 5 scripted demos
    demo_env.reset();
    for (;;) {
      float a[2];
      demo_env.scripted(a);
      Step st = demo_env.step(a, true);
      replay.add(st);
      if (demo_env.done(st)) break;
    }
  }
  if (k == 0) {
    Policy before = Policy::from_bytes(agent.policy_bytes());
    EXPECT_LT(success_rate(before, 50, 77), 0.3);  // the untrained policy does not solve it
  }
  PointEnv env(1 + k);
  std::mt19937 rng(2 + k);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  env.reset();
  const int kWarmup = 300;
  TrainBatch tb;
  for (int t = 0; t < kWarmup + updates; ++t) {
    float s[4], a[2];
    env.obs(s);
    if (t < kWarmup) {
      a[0] = u(rng), a[1] = u(rng);
    } else {
      agent.act(nullptr, s, false, a);
    }
    Step st = env.step(a, false);
    replay.add(st);
    if (env.done(st)) env.reset();
    if (t < kWarmup) continue;
    std::string why;
    EXPECT_TRUE(from_batch(replay.sample(c.batch_size), c.spec, tb, &why)) << why;
    *short_batches += tb.demos < demo_count(c.batch_size, p_d);  // demo fraction honoured
    agent.update(tb);  // UTD 1: one update per env step
  }
  EXPECT_EQ(agent.updates(), updates);
  // Evaluate through the bytes an actor would receive.
  Policy policy = Policy::from_bytes(agent.policy_bytes());
  return success_rate(policy, 50, 123);
}

TEST(PointReach, SacFromStateReachesTheGoalReliablyWithinAFewThousandUpdates) {
  nn::set_num_threads(1);
  const SacConfig c = testing::state_config(4, 2, 64);  // the learner's defaults otherwise
  int short_batches = 0;
  // Measured (2026-12-12) over 10 seeds: success 0.97 mean, 0.90 lowest after 6000 updates;
  // these three: 0.98, 1.00, 0.96. Untrained: < 0.2.
  for (uint32_t k = 0; k < 3; ++k) EXPECT_GE(train_point_reach(k, 6000, c, &short_batches), 0.85) << "seed " << k;
  EXPECT_EQ(short_batches, 0);
}

}  // namespace
}  // namespace lane::learner
