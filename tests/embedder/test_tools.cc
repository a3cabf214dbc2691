// The offline tools' numbers on hand-made latents: near_report (how much experience the bonus reaches).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "embedder/tools.h"

namespace lane::embedder {
namespace {

TEST(NearReport, HandLatents) {
  EmbeddedRecords r;
  // One demo along the x axis, 5 states, T = 4: epsilon = 1.
  r.demos.z = nn::Matf(2, 5);
  r.demos.z << 0, 1, 2, 3, 4, 0, 0, 0, 0, 0;
  r.demos.demo = {0, 0, 0, 0, 0};
  r.demos.t = {0, 1, 2, 3, 4};
  r.demos.length = {4};
  // Episode 0 reached the goal (its last state); episode 1 did not.
  r.others = nn::Matf(2, 5);
  r.others << 0, 4, 4, 2, 10,  //
      0.5, 1.5, 0, 2.5, 0;
  r.others_episode = {0, 0, 0, 1, 1};
  r.others_goal = {false, false, true, false, false};
  r.episode_reached_goal = {true, false};
  // Steps: episode 0 is 0, 2, 4 (length 4: the two non-goal states in its first and third
  // quarter), episode 1 is 0, 1.
  r.others_step = {0, 2, 4, 0, 1};
  r.episode_length = {4, 1};
  // Non-goal states: d / epsilon = 0.5 (t* 0), 1.5 (t* 4), 2.5 (t* 2), 6 (t* 4).
  const NearReport n = near_report(r);
  EXPECT_DOUBLE_EQ(n.epsilon, 1.0);
  EXPECT_DOUBLE_EQ(n.rms_step_ratio, 1.0);  // equal steps: RMS = mean
  EXPECT_EQ(n.states, 4);
  EXPECT_EQ(n.goal_episode_states, 2);
  EXPECT_NEAR(n.median_ratio, 2.5, 1e-6);
  const std::array<double, 4> within{0.25, 0.5, 0.75, 0.75}, within_goal{0.5, 1, 1, 1};
  for (size_t k = 0; k < 4; ++k) {
    EXPECT_NEAR(n.within[k], within[k], 1e-9) << k;
    EXPECT_NEAR(n.within_goal_episodes[k], within_goal[k], 1e-9) << k;
  }
  EXPECT_NEAR(n.phase[0][0], 1, 1e-9);
  EXPECT_NEAR(n.phase[1][0], 0.5, 1e-9);
  EXPECT_NEAR(n.phase[1][3], 0.5, 1e-9);  // t* = T: the last quarter
  EXPECT_NEAR(n.phase[2][2], 1.0 / 3, 1e-9);
  // Own phase: episode 0's state at t 0 (quarter 0) matches t* 0 within 1 epsilon; its state at
  // t 2 of 4 (quarter 2) matches t* 4 (quarter 3) at 1.5 epsilon: near, but not its own phase.
  // Episode 1 did not reach the goal.
  const std::array<int64_t, 4> per_phase{1, 0, 1, 0};
  const std::array<double, 4> at1{1, 0, 0, 0}, at2{1, 0, 0, 0};
  for (size_t q = 0; q < 4; ++q) {
    EXPECT_EQ(n.goal_phase_states[q], per_phase[q]) << q;
    EXPECT_NEAR(n.in_phase[0][q], at1[q], 1e-9) << q;
    EXPECT_NEAR(n.in_phase[1][q], at2[q], 1e-9) << q;
  }
  EXPECT_NEAR(n.phase_agreement[0], 1, 1e-9);  // the one goal-episode state within 1 eps: own phase
  EXPECT_NEAR(n.phase_agreement[1], 0.5, 1e-9);  // within 2: one of the two
}

TEST(NearReport, RmsStepOfUnequalSteps) {
  EmbeddedRecords r;
  // Steps of 1 and 3: epsilon = 2, RMS = sqrt((1 + 9) / 2) = sqrt(5), ratio sqrt(5) / 2.
  r.demos.z = nn::Matf(1, 3);
  r.demos.z << 0, 1, 4;
  r.demos.demo = {0, 0, 0};
  r.demos.t = {0, 1, 2};
  r.demos.length = {2};
  r.others = nn::Matf(1, 0);
  const NearReport n = near_report(r);
  EXPECT_DOUBLE_EQ(n.epsilon, 2.0);
  EXPECT_NEAR(n.rms_step_ratio, std::sqrt(5.0) / 2, 1e-12);
}

TEST(NearReport, NoDemosReachesNothing) {
  EmbeddedRecords r;
  r.demos.z = nn::Matf(2, 0);
  r.others = nn::Matf::Zero(2, 3);
  r.others_episode = {0, 0, 0};
  r.others_goal = {false, false, false};
  r.others_step = {0, 1, 2};
  r.episode_reached_goal = {false};
  r.episode_length = {2};
  const NearReport n = near_report(r);
  EXPECT_EQ(n.states, 0);
  EXPECT_EQ(n.within[0], 0.0);
}

transition_t state_record(int actor, int64_t ep, int step, float x, bool demo) {
  transition_t t{};
  t.actor_id = actor, t.episode_id = ep, t.step = step, t.is_demo = demo;
  t.action_dim = 2, t.action = {0.f, 0.f};
  t.proprio_dim = 2, t.proprio = {x, 0.f};
  return t;
}

// The "no fine-tuning" distance: the frozen features themselves (here the state) stand for the
// latents; no model is needed. Demo x = 0, 1, 2 (epsilon 1); episode states x = 0.5 (d 0.5 to
// x = 0 or 1) and x = 4.5 (d 2.5 to x = 2): half within 1 and 2 epsilon, all within 3.
TEST(EmbedRecords, RawFeaturesNeedNoModel) {
  const std::string path = ::testing::TempDir() + "/embed_records_raw.db";
  std::remove(path.c_str());
  {
    RecordDb db(path);
    for (int t = 0; t <= 2; ++t) db.insert(state_record(0, 0, t, float(t), true));
    db.insert(state_record(1, 7, 0, 0.5f, false));
    db.insert(state_record(1, 7, 1, 4.5f, false));
  }
  LoadedModel m;
  m.features.kind = "state", m.features.state_dim = 2, m.features.cameras = 0;
  m.extractor = make_feature_extractor(m.features);  // m.model stays empty: never called
  RecordDb db(path);
  const EmbeddedRecords r = embed_records(m, db, -1, true);
  ASSERT_EQ(r.others.rows(), 2);
  ASSERT_EQ(r.others.cols(), 2);
  EXPECT_EQ(r.others(0, 1), 4.5f);
  const NearReport n = near_report(r);
  EXPECT_DOUBLE_EQ(n.epsilon, 1.0);
  EXPECT_EQ(n.states, 2);
  EXPECT_DOUBLE_EQ(n.within[0], 0.5);
  EXPECT_DOUBLE_EQ(n.within[1], 0.5);
  EXPECT_DOUBLE_EQ(n.within[2], 1.0);
}

// --until-env-step: the records a model of that age saw. The file: a demo, episode 7 (steps 0-2),
// episode 8 (steps 0-1), a demo after them; at 2 env steps only episode 7's steps 0-2 count (x =
// 0.5, 4.5, 6), its length cut at 2; at 1 step, steps 0-1; at 0 none (a reset alone is not
// experience); the late demo is read at every limit.
TEST(EmbedRecords, UntilEnvStepKeepsTheExperienceOfThatAge) {
  const std::string path = ::testing::TempDir() + "/embed_records_until.db";
  std::remove(path.c_str());
  {
    RecordDb db(path);
    for (int t = 0; t <= 2; ++t) db.insert(state_record(0, 0, t, float(t), true));
    db.insert(state_record(1, 7, 0, 0.5f, false));
    db.insert(state_record(1, 7, 1, 4.5f, false));
    db.insert(state_record(1, 7, 2, 6.0f, false));
    db.insert(state_record(1, 8, 0, 0.5f, false));
    db.insert(state_record(1, 8, 1, 0.5f, false));
    for (int t = 0; t <= 1; ++t) db.insert(state_record(0, 1, t, float(t), true));
  }
  LoadedModel m;
  m.features.kind = "state", m.features.state_dim = 2, m.features.cameras = 0;
  m.extractor = make_feature_extractor(m.features);
  RecordDb db(path);
  for (const auto& [until, states] : std::vector<std::pair<int64_t, int>>{{-1, 5}, {3, 5}, {2, 3}, {1, 2}, {0, 0}}) {
    const EmbeddedRecords r = embed_records(m, db, -1, true, until);
    EXPECT_EQ(r.others.cols(), states) << "until " << until;
    EXPECT_EQ(r.demos.length.size(), 2u) << "until " << until;
    if (until == 2) {
      ASSERT_EQ(r.episode_length.size(), 1u);
      EXPECT_EQ(r.episode_length[0], 2);
      EXPECT_EQ(r.others(0, 2), 6.0f);
    }
  }
}

}  // namespace
}  // namespace lane::embedder
