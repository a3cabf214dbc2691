#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "core/bus/channels.h"
#include "core/bus/node.h"
#include "core/policy/policy.h"
#include "core/store/policy_store.h"
#include "core/bus/policy_transfer.h"
#include "core/bus/transport.h"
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

// The two-camera path (8-byte stores) against the per-byte rule, on sizes with odd pixel counts,
// and the general path for 1 and 3 cameras.
TEST(StackCameras, EveryCameraCountGivesTheRule) {
  std::mt19937 rng(3);
  for (int n : {1, 2, 3})
    for (auto [h, w] : {std::pair<int, int>{1, 2}, {5, 7}, {64, 64}, {1, 1}}) {
      std::vector<uint8_t> cams(size_t(n) * h * w * 3), out(cams.size() + 8, 0xab);
      for (auto& c : cams) c = uint8_t(rng());
      stack_cameras(cams.data(), n, h, w, out.data());
      for (int px = 0; px < h * w; ++px)
        for (int cam = 0; cam < n; ++cam)
          for (int c = 0; c < 3; ++c)
            ASSERT_EQ(out[size_t(px) * 3 * n + 3 * cam + c], cams[(size_t(cam) * h * w + px) * 3 + c])
                << n << " cameras " << h << "x" << w << " pixel " << px;
      for (size_t i = cams.size(); i < out.size(); ++i) ASSERT_EQ(out[i], 0xab) << "wrote past the end";
    }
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

// The policies table: newest / by version, same version replaced, pruned to `keep`, and a read of
// a database without the table finds nothing and creates nothing.
TEST(PolicyStore, SaveLoadReplaceAndPrune) {
  const std::string path = ::testing::TempDir() + "/policy_store_test.db";
  std::remove(path.c_str());
  Db db(path);
  EXPECT_FALSE(load_policy(db).has_value());
  EXPECT_FALSE(db.has_table("policies"));
  for (int64_t v : {3, 4, 5}) save_policy(db, {v, 100 * v, 10 * v, 20 * v, {uint8_t(v), 7}}, 2);
  auto newest = load_policy(db);
  ASSERT_TRUE(newest.has_value());
  EXPECT_EQ(newest->policy_version, 5);
  EXPECT_EQ(newest->updates, 50);
  EXPECT_EQ(newest->env_steps, 100);
  EXPECT_EQ(newest->payload, (std::vector<uint8_t>{5, 7}));
  EXPECT_EQ(load_policy(db, 4)->utime, 400);
  EXPECT_FALSE(load_policy(db, 3).has_value());  // pruned: keep 2
  save_policy(db, {5, 1, 2, 3, {9}}, 2);          // a second checkpoint at the same version
  EXPECT_EQ(load_policy(db)->payload, (std::vector<uint8_t>{9}));
  EXPECT_TRUE(load_policy(db, 4).has_value());
}

// The best-evaluated version survives pruning; only a stored version can be marked.
TEST(PolicyStore, BestPolicyIsKeptFromPruning) {
  const std::string path = ::testing::TempDir() + "/policy_best_test.db";
  std::remove(path.c_str());
  Db db(path);
  EXPECT_FALSE(load_best_policy(db).has_value());
  EXPECT_EQ(newest_policy_version(db), -1);
  for (int64_t v : {1, 2}) save_policy(db, {v, v, v, v, {uint8_t(v)}}, 2);
  EXPECT_FALSE(mark_best_policy(db, {7, 1.0, 10}));  // not stored: nothing marked
  EXPECT_FALSE(load_best_policy(db).has_value());
  EXPECT_TRUE(mark_best_policy(db, {1, 0.9, 10}));
  for (int64_t v : {3, 4, 5}) save_policy(db, {v, v, v, v, {uint8_t(v)}}, 2);
  EXPECT_EQ(newest_policy_version(db), 5);
  EXPECT_TRUE(load_policy(db, 1).has_value());   // the best, kept
  EXPECT_FALSE(load_policy(db, 2).has_value());  // pruned
  EXPECT_FALSE(load_policy(db, 3).has_value());
  auto best = load_best_policy(db);
  ASSERT_TRUE(best.has_value());
  EXPECT_EQ(best->policy_version, 1);
  EXPECT_DOUBLE_EQ(best->success, 0.9);
  EXPECT_EQ(best->episodes, 10);
  EXPECT_TRUE(mark_best_policy(db, {5, 1.0, 10}));  // a newer best: the old one is pruned next time
  save_policy(db, {6, 6, 6, 6, {6}}, 2);
  EXPECT_FALSE(load_policy(db, 1).has_value());
  EXPECT_TRUE(load_policy(db, 5).has_value());
}

TEST(PolicyTransfer, SignedChunksReassembleAndForgedOrReplayedOnesAreRefused) {
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport ta(bus), tb(bus), tc(bus), tspy(bus);
  MacKey key = MacKey::generate();
  Node learner(ta, "learner", key), actor(tb, "actor-0", key), other(tc, "actor-1", MacKey::generate());
  std::vector<std::vector<uint8_t>> captured;  // what a peer on the bus records
  tspy.subscribe(channel::kPolicy, [&](const std::string&, const uint8_t* d, size_t n) {
    captured.emplace_back(d, d + n);
  }, 1000);
  PolicyPublisher pub(learner, 1000);  // small chunks: several per payload
  PolicyReceiver good(actor);
  PolicyReceiver wrong(other);
  std::vector<uint8_t> payload(3500);
  for (size_t i = 0; i < payload.size(); ++i) payload[i] = uint8_t(i * 7);
  EXPECT_EQ(pub.publish(5, payload), 4);
  actor.spin_once(0);
  other.spin_once(0);
  tspy.handle(0);
  auto got = good.take();
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->first, 5);
  EXPECT_EQ(got->second, payload);
  EXPECT_FALSE(wrong.take().has_value());  // another key: every chunk refused by its Node
  EXPECT_EQ(other.rejected(Reject::kBadMac), 4u);
  EXPECT_EQ(wrong.stats().chunks, 0u);
  // The captured v5 chunks with the version raised to INT64_MAX (bytes 8 + header on): the MAC
  // covers the version, so none verifies; re-sent as they were: replays, refused.
  ASSERT_EQ(captured.size(), 4u);
  policy_chunk_t c;
  for (auto bytes : captured) {
    ASSERT_GT(c.decode(bytes.data(), 0, int(bytes.size() - kTrailerBytes)), 0);
    c.version = INT64_MAX;
    std::vector<uint8_t> forged(size_t(c.getEncodedSize()));
    c.encode(forged.data(), 0, int(forged.size()));
    forged.insert(forged.end(), bytes.end() - kTrailerBytes, bytes.end());  // the genuine trailer
    ta.publish(channel::kPolicy, forged.data(), forged.size());
    ta.publish(channel::kPolicy, bytes.data(), bytes.size());
  }
  // A forged chunk ahead of a genuine payload does not get the genuine one refused.
  Node mallory(tc, "learner", MacKey::generate());
  PolicyPublisher(mallory, 1000).publish(6, std::vector<uint8_t>(3500, 1));
  pub.publish(6, payload);
  actor.spin_once(0);
  EXPECT_EQ(actor.rejected(Reject::kBadMac), 4u + 4u);
  EXPECT_EQ(actor.rejected(Reject::kReplayed), 4u);
  got = good.take();
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->first, 6);
  EXPECT_EQ(got->second, payload);
  // An older version is ignored.
  pub.publish(4, payload);
  actor.spin_once(0);
  EXPECT_FALSE(good.take().has_value());
  EXPECT_EQ(good.version(), 6);
  EXPECT_EQ(good.stats().stale, 1u);
}

}  // namespace
}  // namespace lane
