// The SAC losses on numbers a person can check by hand (learner/sac_losses.h), and the agent's
// first temperature step, whose size Adam fixes at the learning rate.
#include <gtest/gtest.h>

#include <cmath>

#include "learner/sac_agent.h"
#include "learner/sac_losses.h"
#include "learner/train_batch.h"
#include "test_util.h"

namespace lane::learner {
namespace {

// r_live = -1, gamma = 0.99: Q >= -1 / 0.01 = -100; r_done = 100: Q <= 100.
const ValueClip kClip{true, -100.f, 100.f};
const ValueClip kNoClip{};

TEST(SacLosses, TdTargetBootstrapsTheSmallerCriticMinusTheEntropyTerm) {
  bool clipped = true;
  // min(-50, -60) - 0.1 * 0.5 = -60.05; y = -1 + 0.99 * -60.05 = -60.4495.
  EXPECT_NEAR(td_target(-1.f, 1.f, -50.f, -60.f, 0.5f, 0.1f, 0.99f, kClip, &clipped), -60.4495f, 1e-4f);
  EXPECT_FALSE(clipped);
  // Terminal (not_done 0): the reward alone.
  EXPECT_FLOAT_EQ(td_target(-1.f, 0.f, -50.f, -60.f, 0.5f, 0.1f, 0.99f, kClip, &clipped), -1.f);
  // A negative log-prob raises the target: -60 - 0.1 * (-2) = -59.8; y = -1 + 0.99 * -59.8 = -60.202.
  EXPECT_NEAR(td_target(-1.f, 1.f, -50.f, -60.f, -2.f, 0.1f, 0.99f, kNoClip, nullptr), -60.202f, 1e-4f);
}

TEST(SacLosses, TdTargetClipAndWithoutIt) {
  bool clipped = false;
  // -1 + 0.99 * (-200 - 0.05) = -199.0495: below r_live / (1 - gamma) = -100.
  EXPECT_FLOAT_EQ(td_target(-1.f, 1.f, -200.f, -190.f, 0.5f, 0.1f, 0.99f, kClip, &clipped), -100.f);
  EXPECT_TRUE(clipped);
  EXPECT_NEAR(td_target(-1.f, 1.f, -200.f, -190.f, 0.5f, 0.1f, 0.99f, kNoClip, &clipped), -199.0495f, 1e-3f);
  EXPECT_FALSE(clipped);
  // A terminal reward of 1000 is above r_done = 100.
  EXPECT_FLOAT_EQ(td_target(1000.f, 0.f, 0.f, 0.f, 0.f, 0.1f, 0.99f, kClip, &clipped), 100.f);
  EXPECT_TRUE(clipped);
  EXPECT_FLOAT_EQ(td_target(1000.f, 0.f, 0.f, 0.f, 0.f, 0.1f, 0.99f, kNoClip, &clipped), 1000.f);
}

TEST(SacLosses, ActorLossTakesTheSmallerCriticPerTuple) {
  nn::Matf q1(1, 2), q2(1, 2), logp(1, 2), d1, d2;
  q1 << 1.f, 5.f;
  q2 << 2.f, 3.f;
  logp << 0.5f, -1.f;
  // Tuple 0: 0.2 * 0.5 - min(1, 2) = -0.9; tuple 1: 0.2 * -1 - min(5, 3) = -3.2; mean -2.05.
  EXPECT_NEAR(actor_loss(q1, q2, logp, 0.2f, d1, d2), -2.05f, 1e-6f);
  EXPECT_FLOAT_EQ(d1(0, 0), -0.5f);  // -1/n where Q1 is the smaller
  EXPECT_FLOAT_EQ(d1(0, 1), 0.f);
  EXPECT_FLOAT_EQ(d2(0, 0), 0.f);
  EXPECT_FLOAT_EQ(d2(0, 1), -0.5f);
  q2(0, 0) = 1.f;  // a tie goes to Q1
  actor_loss(q1, q2, logp, 0.2f, d1, d2);
  EXPECT_FLOAT_EQ(d1(0, 0), -0.5f);
  EXPECT_FLOAT_EQ(d2(0, 0), 0.f);
}

TEST(SacLosses, TemperatureLossAgainstTargetEntropyMinusActionDim) {
  // |A| = 2: H_target = -2. Entropy 1.5 -> 0.1 * (1.5 + 2) = 0.35 > 0: the temperature falls.
  EXPECT_FLOAT_EQ(temperature_loss(0.1f, 1.5f, -2.f), 0.35f);
  // Entropy below the target: negative, the temperature rises.
  EXPECT_FLOAT_EQ(temperature_loss(0.1f, -3.f, -2.f), -0.1f);
  SacConfig c = testing::state_config(2, 2);
  EXPECT_FLOAT_EQ(c.entropy_target(), -2.f);
}

// Adam's first step moves log T by the learning rate against the gradient's sign. A fresh policy
// has a small std (log std mid-way in [log_std_min, log_std_max]): its entropy on a 2-d action is
// below -2, the loss negative, so T = 0.1 -> exp(log 0.1 + alpha_lr).
TEST(SacLosses, FirstTemperatureStepIsTheLearningRateDown) {
  SacConfig c = testing::state_config(2, 2);
  SacAgent agent(c);
  TrainBatch tb;
  std::string why;
  ASSERT_TRUE(from_batch(testing::random_batch(c.spec, 16, 4), c.spec, tb, &why)) << why;
  agent.update(tb);                       // critic only (actor_every 2)
  const UpdateInfo info = agent.update(tb);  // actor and temperature
  ASSERT_TRUE(info.actor_updated);
  ASSERT_LT(info.entropy, c.entropy_target());
  EXPECT_NEAR(info.alpha_loss, 0.1f * (info.entropy + 2.f), 1e-6f);
  EXPECT_NEAR(agent.temperature(), std::exp(std::log(0.1f) + float(c.alpha_lr)), 1e-6f);
}

}  // namespace
}  // namespace lane::learner
