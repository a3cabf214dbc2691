#include <gtest/gtest.h>

#include <cmath>

#include "core/nn/serialize.h"
#include "learner/adam.h"
#include "learner/sac_agent.h"
#include "learner/train_batch.h"
#include "test_util.h"

namespace lane::learner {
namespace {

using testing::pixel_config;
using testing::random_batch;
using testing::state_config;

TrainBatch prepared(const Batch& b, const PolicySpec& s) {
  TrainBatch tb;
  std::string why;
  EXPECT_TRUE(from_batch(b, s, tb, &why)) << why;
  return tb;
}

TEST(Adam, FirstStepMovesByLearningRateAndStateRoundTrips) {
  nn::Param<float> p("p", 1, 2);
  p.value << 1.f, -2.f;
  p.grad << 0.5f, -3.f;
  Adam opt({&p}, Adam::Options{0.1f});
  opt.step(true);  // bias-corrected m/sqrt(v) = sign(g) on the first step; gradients cleared
  EXPECT_NEAR(p.value(0, 0), 0.9f, 1e-6f);
  EXPECT_NEAR(p.value(0, 1), -1.9f, 1e-6f);
  EXPECT_EQ(p.grad.squaredNorm(), 0.f);
  auto saved = save_adam(opt);
  nn::Param<float> q("p", 1, 2);
  q.value = p.value;
  Adam opt2({&q}, Adam::Options{0.1f});
  load_adam(opt2, saved);
  EXPECT_EQ(opt2.steps(), 1);
  p.grad << 1.f, 1.f;
  q.grad << 1.f, 1.f;
  opt.step(true);
  opt2.step(true);
  EXPECT_EQ(p.value, q.value);
  // Step counts beyond float precision survive (bias correction depends on them).
  opt.set_steps(40000001);
  load_adam(opt2, save_adam(opt));
  EXPECT_EQ(opt2.steps(), 40000001);
  nn::Param<float> wrong("other", 1, 2);
  Adam opt3({&wrong}, Adam::Options{0.1f});
  EXPECT_THROW(load_adam(opt3, saved), nn::FormatError);
}

TEST(TrainBatch, TimeLimitBootstrapsTerminalDoesNot) {
  SacConfig c = state_config(2, 2);
  Batch b = random_batch(c.spec, 3, 1);
  b.terminal = {1, 0, 0};
  b.truncated = {0, 1, 0};
  b.is_demo = {1, 0, 1};
  b.bonus = {0.f, -0.5f, -0.25f};
  TrainBatch tb = prepared(b, c.spec);
  EXPECT_EQ(tb.not_done(0, 0), 0.f);
  EXPECT_EQ(tb.not_done(0, 1), 1.f);  // time limit: not terminal
  EXPECT_EQ(tb.not_done(0, 2), 1.f);
  EXPECT_EQ(tb.demos, 2);
  EXPECT_DOUBLE_EQ(tb.mean_bonus, -0.25);
}

TEST(TrainBatch, RejectsWrongShapesAndNaN) {
  SacConfig c = pixel_config();
  TrainBatch tb;
  std::string why;
  Batch b = random_batch(c.spec, 4, 2);
  EXPECT_TRUE(from_batch(b, c.spec, tb, &why));
  Batch wrong = b;
  wrong.height = 8;
  EXPECT_FALSE(from_batch(wrong, c.spec, tb, &why));
  EXPECT_NE(why.find("images"), std::string::npos);
  wrong = b;
  wrong.actions.pop_back();
  EXPECT_FALSE(from_batch(wrong, c.spec, tb, &why));
  wrong = b;
  wrong.reward_dense[2] = std::nanf("");
  EXPECT_FALSE(from_batch(wrong, c.spec, tb, &why));
  EXPECT_NE(why.find("NaN"), std::string::npos);
  wrong = b;
  wrong.actions[0] = 1.5f;
  EXPECT_FALSE(from_batch(wrong, c.spec, tb, &why));
}

TEST(SacAgent, TdTargetIsClippedToTheValueBounds) {
  SacConfig c = state_config(2, 2);
  c.batch_size = 8;
  SacAgent agent(c);
  Batch b = random_batch(c.spec, 8, 3);
  // Terminal: y = r exactly. r = +1000 must clip to r_done = 100.
  b.terminal.assign(8, 1);
  b.reward_dense.assign(8, 1000.f);
  UpdateInfo info = agent.update(prepared(b, c.spec));
  EXPECT_FLOAT_EQ(info.target_mean, 100.f);
  EXPECT_FLOAT_EQ(info.clipped_fraction, 1.f);
  // Non-terminal with a hugely negative reward: y clips to r_live / (1 - gamma) = -100.
  b.terminal.assign(8, 0);
  b.reward_dense.assign(8, -1000.f);
  info = agent.update(prepared(b, c.spec));
  // In float the bound is -1 / (1 - 0.99f) = -100.0001 (0.99 is not exact), and the mean over 8
  // adds a few ulps (7.6e-6 each at 100) in whatever order the build's vector width sums them.
  EXPECT_NEAR(info.target_mean, -100.f, 2e-4f);
  // Without the clip, a terminal target is the reward itself.
  c.value_clip = false;
  SacAgent raw(c);
  b.terminal.assign(8, 1);
  b.reward_dense.assign(8, 1000.f);
  info = raw.update(prepared(b, c.spec));
  EXPECT_FLOAT_EQ(info.target_mean, 1000.f);
  EXPECT_EQ(info.clipped_fraction, 0.f);
}

TEST(SacAgent, ActorTemperatureAndTargetsEveryTwoUpdates) {
  SacConfig c = state_config(2, 2);
  SacAgent agent(c);
  Batch b = random_batch(c.spec, 16, 4);
  TrainBatch tb = prepared(b, c.spec);
  const float t0 = agent.temperature();
  EXPECT_NEAR(t0, 0.1f, 1e-7f);
  EXPECT_FALSE(agent.update(tb).actor_updated);
  EXPECT_EQ(agent.temperature(), t0);
  EXPECT_TRUE(agent.update(tb).actor_updated);
  EXPECT_NE(agent.temperature(), t0);
}

TEST(SacAgent, NonFiniteLossStopsWithoutTouchingWeights) {
  SacConfig c = state_config(2, 2);
  SacAgent agent(c);
  TrainBatch tb = prepared(random_batch(c.spec, 8, 5), c.spec);
  agent.update(tb);
  auto before = nn::serialize_params(agent.all_params());
  tb.reward(0, 3) = std::nanf("");
  EXPECT_THROW(agent.update(tb), DivergedError);
  EXPECT_EQ(nn::serialize_params(agent.all_params()), before);
  EXPECT_EQ(agent.updates(), 1);
}

TEST(SacAgent, CheckpointResumeGivesTheSameNextUpdate) {
  SacConfig c = pixel_config();
  SacAgent a(c);
  TrainBatch tb = prepared(random_batch(c.spec, 16, 6), c.spec);
  for (int i = 0; i < 3; ++i) a.update(tb);
  std::vector<uint8_t> state = a.save_state();
  UpdateInfo ia = a.update(tb);

  SacConfig other = c;
  other.seed = 99;  // different init and RNG: everything must come from the checkpoint
  SacAgent b(other);
  b.load_state(state);
  EXPECT_EQ(b.updates(), 3);
  UpdateInfo ib = b.update(tb);
  EXPECT_EQ(ia.critic_loss, ib.critic_loss);
  EXPECT_EQ(ia.actor_loss, ib.actor_loss);
  EXPECT_EQ(a.save_state(), b.save_state());
}

TEST(SacAgent, WithoutTargetEncoderTheTargetCriticsReadTheOnlineFeatures) {
  // learner.target_encoder=false reads o' through the online encoder. A target encoder that
  // copies the online one before every update (encoder_tau 1, targets every update) must then
  // give the same bits, update by update; the critic targets are Polyak-averaged in both.
  SacConfig online = pixel_config();
  online.target_every = 1;
  online.target_encoder = false;
  SacConfig copied = online;
  copied.target_encoder = true;
  copied.encoder_tau = 1.f;
  SacAgent a(online), b(copied);
  TrainBatch tb = prepared(random_batch(online.spec, 16, 8), online.spec);
  for (int i = 0; i < 4; ++i) {
    UpdateInfo ia = a.update(tb), ib = b.update(tb);
    EXPECT_EQ(ia.target_mean, ib.target_mean) << "update " << i;
    EXPECT_EQ(ia.critic_loss, ib.critic_loss) << "update " << i;
  }
  EXPECT_EQ(a.policy_bytes(), b.policy_bytes());
  // With the paper's slow target encoder (tau 0.05) the targets differ from the first update
  // on which the online encoder has moved: the switch is not a no-op.
  SacConfig slow = copied;
  slow.encoder_tau = 0.05f;
  SacAgent c(online), d(slow);
  c.update(tb);
  d.update(tb);
  EXPECT_NE(c.update(tb).target_mean, d.update(tb).target_mean);
}

TEST(SacAgent, LoadStateRejectsAnotherArchitecture) {
  SacConfig c = pixel_config();
  SacAgent a(c);
  c.spec.hidden = 16;
  SacAgent b(c);
  auto before = b.save_state();
  EXPECT_THROW(b.load_state(a.save_state()), nn::FormatError);
  EXPECT_EQ(b.save_state(), before);
  // Critics with LayerNorm are another architecture too.
  SacConfig ln = pixel_config();
  ln.critic_layernorm = true;
  SacAgent d(ln);
  EXPECT_THROW(d.load_state(a.save_state()), nn::FormatError);
  EXPECT_NO_THROW(SacAgent(ln).load_state(d.save_state()));
}

TEST(SacAgent, BcPretrainingLowersDemoActionError) {
  // Demo actions are a function of the image (mean brightness of camera 0) and proprio.
  SacConfig c = pixel_config();
  SacAgent agent(c);
  Batch b = random_batch(c.spec, 32, 7);
  const size_t img = size_t(c.spec.image_bytes());
  for (size_t i = 0; i < b.size(); ++i) {
    const uint8_t level = uint8_t(i * 8);
    for (size_t k = 0; k < img / 2; ++k) b.obs[i * img + k] = level;
    b.actions[i * 3 + 0] = float(level) / 255.f * 1.6f - 0.8f;
    b.actions[i * 3 + 1] = 0.5f * b.proprio[i * 2];
    b.actions[i * 3 + 2] = -0.3f;
  }
  c.augment = false;
  TrainBatch tb = prepared(b, c.spec);
  const float before = agent.action_error(tb);
  for (int i = 0; i < 300; ++i) agent.bc_update(tb);
  const float after = agent.action_error(tb);
  EXPECT_LT(after, 0.2f * before) << before << " -> " << after;
  EXPECT_EQ(agent.bc_updates(), 300);
}

}  // namespace
}  // namespace lane::learner
