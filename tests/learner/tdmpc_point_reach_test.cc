// TD-MPC on the learners' tiny task from state (tests/learner/point_env.h), in-process: the
// agent's updates on windows of H steps from whole episodes, actions planned with MPPI in the
// learned latent model, a few scripted demos appended to the data and drawn at kappa (MoDem's
// "TD-MPC + demos" baseline; MoDem's own phases are the service's), drawn by PER as TD-MPC draws.
// Rewards: kRDone at the goal, 0 otherwise (MoDem's sparse 0 / 1, scaled: see kRDone).
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <vector>

#include "core/demo_count.h"
#include "core/policy/mppi.h"
#include "core/nn/optim.h"
#include "learner/tdmpc_agent.h"
#include "point_env.h"

namespace lane::learner {
namespace {

using testing::PointEnv;
using testing::Step;

// The success reward. MoDem's tasks pay 1 on every step after success until the episode ends;
// here success ends the episode, so one reward carries it. At 1 the values stayed near 0 and
// the planner did not learn in 3,000 steps (success 0.12-0.24); at 10 (below TD-MPC's loss clamp
// of 1e4 on squared errors) it did.
constexpr float kRDone = 10.f;

// Whole episodes; windows of H consecutive steps inside one episode, drawn with demo_count(B, kappa)
// demo windows per batch and, as TD-MPC / MoDem, prioritized (PER, alpha 0.6, beta 0.4; new
// windows at the highest priority so far; weights normalised by the batch maximum).
class WindowReplay {
 public:
  explicit WindowReplay(int horizon, uint32_t seed) : h_(horizon), rng_(seed) {}
  void add_episode(std::vector<Step> ep, bool demo) {
    if (int(ep.size()) < h_) return;
    episodes_.push_back(std::move(ep));
    Set& set = demo ? demo_ : online_;
    for (int s = 0; s + h_ <= int(episodes_.back().size()); ++s) {
      set.windows.push_back({episodes_.size() - 1, size_t(s)});
      set.priority.push_back(max_priority_);
    }
  }
  size_t online_windows() const { return online_.windows.size(); }
  SeqBatch sample(int n, float kappa, int* demo_windows) {
    SeqBatch b;
    b.size = n;
    b.proprio.assign(size_t(h_ + 1), nn::Matf(4, n));
    b.action.assign(size_t(h_), nn::Matf(2, n));
    b.reward.assign(size_t(h_), nn::Matf(1, n));
    b.not_done.assign(size_t(h_), nn::Matf(1, n));
    b.weight.resize(1, n);
    const int n_demo = online_.windows.empty() ? n : demo_count(n, kappa);
    *demo_windows += n_demo;
    drawn_.clear();
    for (Set* set : {&demo_, &online_}) {
      const int m = set == &demo_ ? n_demo : n - n_demo;
      if (m == 0) continue;
      std::vector<double> p(set->priority.size());
      for (size_t j = 0; j < p.size(); ++j) p[j] = std::pow(set->priority[j], kAlpha);
      std::discrete_distribution<size_t> pick(p.begin(), p.end());
      const double total = std::accumulate(p.begin(), p.end(), 0.0);
      for (int i = 0; i < m; ++i) {
        const size_t j = pick(rng_);
        drawn_.push_back({set, j});
        b.weight(0, Eigen::Index(drawn_.size() - 1)) = float(std::pow(double(p.size()) * p[j] / total, -kBeta));
      }
    }
    b.weight /= b.weight.maxCoeff();
    for (int i = 0; i < n; ++i) {
      const auto [e, s] = drawn_[size_t(i)].first->windows[drawn_[size_t(i)].second];
      for (int t = 0; t < h_; ++t) {
        const Step& st = episodes_[e][s + size_t(t)];
        for (int k = 0; k < 4; ++k) b.proprio[size_t(t)](k, i) = st.s[k], b.proprio[size_t(t + 1)](k, i) = st.s2[k];
        b.action[size_t(t)](0, i) = st.a[0], b.action[size_t(t)](1, i) = st.a[1];
        b.reward[size_t(t)](0, i) = st.r;
        b.not_done[size_t(t)](0, i) = st.terminal ? 0.f : 1.f;
      }
    }
    return b;
  }
  // The last batch's windows get the update's priorities (+ 1e-6, as TD-MPC).
  void update_priorities(const std::vector<float>& pr) {
    for (size_t i = 0; i < drawn_.size() && i < pr.size(); ++i) {
      const double v = double(pr[i]) + 1e-6;
      drawn_[i].first->priority[drawn_[i].second] = v;
      max_priority_ = std::max(max_priority_, v);
    }
  }

 private:
  static constexpr double kAlpha = 0.6, kBeta = 0.4;
  struct Set {
    std::vector<std::pair<size_t, size_t>> windows;  // (episode, first step)
    std::vector<double> priority;
  };
  int h_;
  std::mt19937 rng_;
  std::vector<std::vector<Step>> episodes_;
  Set demo_, online_;
  double max_priority_ = 1;
  std::vector<std::pair<Set*, size_t>> drawn_;
};

TdmpcConfig point_config(uint32_t seed) {
  TdmpcConfig c;
  c.spec.obs.n_cameras = 0;
  c.spec.obs.proprio_dim = 4;
  c.spec.obs.action_dim = 2;
  c.spec.latent_dim = 16;
  c.spec.enc_dim = 64;
  c.spec.mlp_dim = 64;
  c.batch_size = 64;
  c.horizon = 3;
  c.lr = 1e-3f;  // TD-MPC's for state inputs (MoDem's 3e-4 is for pixels)
  c.seed = seed;
  return c;
}

MppiOptions point_planner() {
  MppiOptions o;
  o.horizon = 3;
  o.samples = 64;
  o.elites = 8;
  o.iterations = 4;
  return o;
}

// Episodes of the planner (explore = false) from fresh starts; the fraction that reach the goal.
double plan_success(TdmpcAgent& agent, int episodes, uint32_t seed) {
  PointEnv env(seed, 0.f, 1.f);
  MppiPlanner planner(2, point_planner());
  TdmpcPlanningModel pm(agent.model());
  std::mt19937 rng(seed);
  nn::Matf z;
  int ok = 0;
  for (int e = 0; e < episodes; ++e) {
    env.reset();
    for (bool first = true;; first = false) {
      float s[4], a[2];
      env.obs(s);
      agent.encode(nullptr, s, z);
      planner.plan(pm, z, planner.options().horizon, 0.05f, false, first, rng, a);
      const Step st = env.step(a, false);
      if (st.terminal) ++ok;
      if (env.done(st)) break;
    }
  }
  return double(ok) / episodes;
}

// 5 scripted demos, `seed_steps` random steps, then planning with one update per env step.
double train_point_reach(uint32_t k, int steps, int* demo_windows, int* batches) {
  const TdmpcConfig c = point_config(3 + k);
  TdmpcAgent agent(c);
  WindowReplay replay(c.horizon, 11 + k);
  PointEnv demo_env(5 + k, 0.f, kRDone);
  for (int e = 0; e < 5; ++e) {
    demo_env.reset();
    std::vector<Step> ep;
    for (;;) {
      float a[2];
      demo_env.scripted(a);
      ep.push_back(demo_env.step(a, true));
      if (demo_env.done(ep.back())) break;
    }
    replay.add_episode(std::move(ep), true);
  }
  if (k == 0) {
    EXPECT_LT(plan_success(agent, 30, 77), 0.3);  // the untrained model does not solve it
  }
  PointEnv env(1 + k, 0.f, kRDone);
  MppiPlanner planner(2, point_planner());
  TdmpcPlanningModel pm(agent.model());
  std::mt19937 rng(2 + k);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  const int kSeedSteps = 300;
  const float kappa = 0.25f;
  std::vector<Step> ep;
  nn::Matf z;
  env.reset();
  bool first = true;
  for (int t = 0; t < steps; ++t) {
    float s[4], a[2];
    env.obs(s);
    if (t < kSeedSteps) {
      a[0] = u(rng), a[1] = u(rng);
    } else {
      agent.encode(nullptr, s, z);
      // TD-MPC's exploration schedule: the std's lower clamp from 0.5 to 0.05 (here over 2,000 steps).
      const float min_std = std::max(0.05f, 0.5f - 0.45f * float(t - kSeedSteps) / 2000.f);
      planner.plan(pm, z, c.horizon, min_std, true, first, rng, a);
    }
    first = false;
    ep.push_back(env.step(a, false));
    if (env.done(ep.back())) {
      replay.add_episode(std::move(ep), false);
      ep.clear();
      env.reset();
      first = true;
    }
    if (t < kSeedSteps || replay.online_windows() == 0) continue;
    const TdmpcUpdateInfo info = agent.update(replay.sample(c.batch_size, kappa, demo_windows));
    replay.update_priorities(info.priority);
    ++*batches;
  }
  return plan_success(agent, 50, 123);
}

// Measured (2026-12-17, this build) on the three seeds, success of the planner over 50 fresh
// episodes after 4,000 env steps: 0.54, >= 0.8, >= 0.8 (another 30-episode evaluation: 0.50,
// 0.87, 0.93). TD-MPC here is less reliable than SAC (0.90-1.00 on its point test): its success
// moves up and down with training (seed 2: 0.93 at 4,000 steps, 0.40 at 5,000; other budgets and
// settings in docs/LEARNER.md). So the bar is "learned on every seed" (untrained < 0.3) and
// "mostly solved on average", not 0.8 on each.
TEST(PointReach, TdmpcWithPlanningReachesTheGoalFromState) {
  nn::set_num_threads(1);
  int demo_windows = 0, batches = 0;
  double sum = 0;
  for (uint32_t k = 0; k < 3; ++k) {
    const double s = train_point_reach(k, 4000, &demo_windows, &batches);
    EXPECT_GE(s, 0.4) << "seed " << k;
    sum += s;
  }
  EXPECT_GE(sum / 3, 0.7);
  EXPECT_EQ(demo_windows, batches * demo_count(64, 0.25));  // kappa: 16 of 64 windows are demos
}

}  // namespace
}  // namespace lane::learner
