// The serve point (embedder.serve_lag x embed_every env steps): a round starts at each multiple of embed_every env
// steps and its model is served at exactly that point + serve_lag, however early it finished;
// pace_steps() says how far the actors may go meanwhile. Unpaced (-1), a model serves when trained.
#include <gtest/gtest.h>

#include <limits>
#include <random>

#include "embedder/embedder.h"

namespace lane::embedder {
namespace {

constexpr int kBig = std::numeric_limits<int>::max();

// A state-feature embedder with one demo cached; rounds every 20 env steps, 30 training steps each.
struct Rig {
  Embedder e;
  std::mt19937 rng{3};
  int64_t steps = 0;
  explicit Rig(int64_t serve_lag) : e(options(serve_lag)) {
    for (int t = 0; t <= 4; ++t) add(-1, t, 0.25f * float(t), true);
  }
  static EmbedderOptions options(int64_t serve_lag) {
    EmbedderOptions o;
    o.features.kind = "state";
    o.features.state_dim = 2;
    o.model.action_dim = 2;
    o.model.hidden = {16};
    o.train.batch = 8;
    o.train.max_iters = o.train.min_iters = 30;
    o.embed_every = 20;
    o.serve_lag = serve_lag;
    o.min_spread = 0;
    return o;
  }
  void add(int actor, int t, float x, bool demo) {
    std::uniform_real_distribution<float> u(-1.f, 1.f);
    float s[2] = {x, u(rng)}, a[2] = {u(rng), u(rng)};
    ObservationView v{0, 0, 0, nullptr, s, 2};
    e.add_record({actor, 1, t}, v, a, 2, demo, false, true);
  }
  // One online env step (episode 1 of actor 0), then the service's slice: train to the end.
  // Returns whether a model (or a rejection) was served in it.
  bool step() {
    if (steps == 0) add(0, 0, 0.f, false);  // the episode's first observation: not an env step
    ++steps;
    add(0, int(steps), 0.01f * float(steps), false);
    return (e.round_due() || e.training() || e.serve_due()) && e.work(kBig);
  }
};

// serve_lag 10: round 1 starts at env step 20, trains at once, is held until step 30; round 2
// starts at 40 and serves at 50. The pace is 30 (20 + 10) until the first model serves, then 50.
TEST(ServePoint, AModelServesExactlyServeLagStepsAfterItsRoundStarts) {
  Rig r(10);
  EXPECT_EQ(r.e.pace_steps(), 30);
  std::vector<int64_t> served_at;
  while (r.steps < 55) {
    if (r.step()) served_at.push_back(r.steps);
    if (r.steps == 19) {
      EXPECT_FALSE(r.e.holding()) << "no round before its schedule point";
    }
    if (r.steps == 25) {
      EXPECT_TRUE(r.e.holding()) << "trained in the slice of step 20, held";
      EXPECT_EQ(r.e.status().model_version, 0);
      EXPECT_EQ(r.e.pace_steps(), 30);
    }
    if (r.steps == 30) {
      EXPECT_EQ(r.e.pace_steps(), 50) << "round 2 (step 40) + 10";
    }
  }
  EXPECT_EQ(served_at, (std::vector<int64_t>{30, 50}));
  EXPECT_EQ(r.e.status().model_version, 2);
}

// serve_lag 0 is the authors' synchronous schedule: the model serves at its round's start.
// Unpaced (-1): served as soon as trained, and no pace.
TEST(ServePoint, LagZeroServesAtTheRoundUnpacedServesWhenTrained) {
  for (int64_t lag : {int64_t(0), int64_t(-1)}) {
    Rig r(lag);
    EXPECT_EQ(r.e.pace_steps(), lag < 0 ? -1 : 20);
    std::vector<int64_t> served_at;
    while (r.steps < 45)
      if (r.step()) served_at.push_back(r.steps);
    EXPECT_EQ(served_at, (std::vector<int64_t>{20, 40})) << "lag " << lag;
    EXPECT_FALSE(r.e.holding());
  }
}

// The service's way out when env steps stop short of the serve point: release_hold() serves the
// held model at the next work(), and the schedule goes on from the round's point.
TEST(ServePoint, AReleasedHoldServesEarly) {
  Rig r(15);
  while (r.steps < 22) EXPECT_FALSE(r.step());
  ASSERT_TRUE(r.e.holding());
  EXPECT_FALSE(r.e.serve_due());
  r.e.release_hold();
  EXPECT_TRUE(r.e.serve_due());
  EXPECT_TRUE(r.e.work(kBig));
  EXPECT_EQ(r.e.status().model_version, 1);
  EXPECT_EQ(r.e.pace_steps(), 55) << "the next round's point 40 + 15";
  while (r.steps < 39) EXPECT_FALSE(r.step());
  EXPECT_FALSE(r.step()) << "round 2 starts at 40, held to 55";
  EXPECT_TRUE(r.e.holding());
}

// After a restart the schedule resumes at the next multiple of embed_every past the restored count.
TEST(ServePoint, RestoreResumesAtTheNextSchedulePoint) {
  Rig r(10);
  r.e.restore(3, 47);
  EXPECT_EQ(r.e.pace_steps(), 70);  // 60 + 10
  EXPECT_FALSE(r.e.round_due());
}

}  // namespace
}  // namespace lane::embedder
