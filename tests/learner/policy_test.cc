#include <gtest/gtest.h>

#include "core/node.h"
#include "core/policy.h"
#include "core/policy_transfer.h"
#include "core/transport.h"
#include "learner/sac_agent.h"
#include "test_util.h"

namespace lane {
namespace {

using learner::testing::pixel_config;

TEST(StackCameras, InterleavesCamerasPerPixel) {
  // 2 cameras of 1x2 pixels: cam0 = [1 2 3][4 5 6], cam1 = [7 8 9][10 11 12].
  const uint8_t cams[12] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
  uint8_t out[12];
  stack_cameras(cams, 2, 1, 2, out);
  const uint8_t want[12] = {1, 2, 3, 7, 8, 9, 4, 5, 6, 10, 11, 12};
  for (int i = 0; i < 12; ++i) EXPECT_EQ(out[i], want[i]) << i;
}

TEST(Policy, BytesRoundTripActsLikeTheLearner) {
  learner::SacAgent agent(pixel_config());
  std::vector<uint8_t> bytes = agent.policy_bytes();
  Policy p = Policy::from_bytes(bytes);
  EXPECT_TRUE(p.spec() == pixel_config().spec);
  Batch b = learner::testing::random_batch(p.spec(), 1, 3);
  float want[3], got[3];
  std::mt19937 rng(1);
  agent.act(b.obs.data(), b.proprio.data(), true, want);
  p.act(b.obs.data(), b.proprio.data(), true, rng, got);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(got[i], want[i], 1e-5f);
  // Stochastic actions stay in [-1, 1] and differ from the mean.
  float s[3];
  p.act(b.obs.data(), b.proprio.data(), false, rng, s);
  bool differs = false;
  for (int i = 0; i < 3; ++i) {
    EXPECT_LE(std::abs(s[i]), 1.f);
    differs |= std::abs(s[i] - got[i]) > 1e-6f;
  }
  EXPECT_TRUE(differs);
}

TEST(Policy, RejectsCorruptBytes) {
  learner::SacAgent agent(pixel_config());
  std::vector<uint8_t> bytes = agent.policy_bytes();
  std::vector<uint8_t> cut(bytes.begin(), bytes.end() - 4);
  EXPECT_THROW(Policy::from_bytes(cut), nn::FormatError);
  std::vector<uint8_t> bad = bytes;
  bad[0] ^= 1;
  EXPECT_THROW(Policy::from_bytes(bad), nn::FormatError);
  bad = bytes;
  bad[8 + 4 * 4] = 9;  // action_dim 3 -> 9: parameter shapes no longer match
  EXPECT_THROW(Policy::from_bytes(bad), nn::FormatError);
}

TEST(PolicyTransfer, SignedChunksReassembleAndWrongKeysAreRefused) {
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport ta(bus), tb(bus), tc(bus);
  Node learner(ta, "learner"), actor(tb, "actor-0"), other(tc, "actor-1");
  MacKey key = MacKey::generate();
  PolicyPublisher pub(learner, key, 1000);  // small chunks: several per payload
  PolicyReceiver good(actor, key);
  PolicyReceiver wrong(other, MacKey::generate());
  std::vector<uint8_t> payload(3500);
  for (size_t i = 0; i < payload.size(); ++i) payload[i] = uint8_t(i * 7);
  EXPECT_EQ(pub.publish(5, payload), 4);
  actor.spin_once(0);
  other.spin_once(0);
  auto got = good.take();
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->first, 5);
  EXPECT_EQ(got->second, payload);
  EXPECT_FALSE(wrong.take().has_value());
  EXPECT_EQ(wrong.stats().bad_mac, 1u);
  // An older version is ignored; unsigned payloads are refused by a keyed receiver.
  pub.publish(4, payload);
  PolicyPublisher unsigned_pub(learner, std::nullopt, 1000);
  unsigned_pub.publish(9, payload);
  actor.spin_once(0);
  EXPECT_FALSE(good.take().has_value());
  EXPECT_EQ(good.version(), 5);
  EXPECT_EQ(good.stats().bad_mac, 1u);
}

}  // namespace
}  // namespace lane
