// The feature cache: transitions linked whatever order records arrive in, and the FIFO at the
// replay's capacity (oldest online records leave first, demos stay, indices and stored views
// move together), worked out by hand below; and the embedder applying it at a round's start.
#include <gtest/gtest.h>

#include <vector>

#include "embedder/embedder.h"
#include "embedder/feature_cache.h"

namespace lane::embedder {
namespace {

// Record r's one view holds (r / 255, step / 255), exact in bytes too; its action is r.
void add(FeatureCache& c, int r, int actor, int ep, int step, bool demo) {
  const float views[2] = {float(r) / 255.f, float(step) / 255.f}, action = float(r);
  ASSERT_GE(c.add({actor, ep, step}, views, &action, demo, false), 0);
}

int id_of(const FeatureCache& c, int actor, int ep, int step) {
  const int64_t i = c.find({actor, ep, step});
  if (i < 0) return -1;
  float v[2];
  c.copy_view(i, 0, v);
  return int(v[0] * 255.f + 0.5f);
}

TEST(FeatureCache, LinksTransitionsWhateverOrderRecordsArriveIn) {
  FeatureCache c(2, 0, 1, false);
  add(c, 0, 1, 5, 2, false);
  add(c, 1, 1, 5, 0, false);
  EXPECT_EQ(c.n_transitions(), 0u);  // 0 and 2 are not consecutive
  add(c, 2, 1, 5, 1, false);          // links 0 -> 1 and 1 -> 2
  EXPECT_EQ(c.n_transitions(), 2u);
  EXPECT_EQ(c.record(c.find({1, 5, 2})).prev, c.find({1, 5, 1}));
  EXPECT_EQ(c.record(c.find({1, 5, 1})).prev, c.find({1, 5, 0}));
  EXPECT_EQ(c.online_records(), 3u);
  EXPECT_EQ(c.online_transitions(), 2u);
}

class FeatureCacheFifo : public ::testing::TestWithParam<bool> {};  // stored as floats | bytes

TEST_P(FeatureCacheFifo, DropsTheOldestOnlineRecordsAndKeepsDemos) {
  FeatureCache c(2, 0, 1, GetParam());
  // Added in this order: online episode A (actor 1, ep 1) steps 0-1 (records 0, 1), a demo (actor 0,
  // ep 9) steps 0-2 (records 2-4), A's steps 2-3 (5, 6), online episode B (actor 2, ep 1) steps 0-2
  // (7-9). Online transitions: A 0->1->2->3 (3) + B (2) = 5; the demo's 2 are not counted.
  add(c, 0, 1, 1, 0, false);
  add(c, 1, 1, 1, 1, false);
  for (int t = 0; t <= 2; ++t) add(c, 2 + t, 0, 9, t, true);
  add(c, 5, 1, 1, 2, false);
  add(c, 6, 1, 1, 3, false);
  for (int t = 0; t <= 2; ++t) add(c, 7 + t, 2, 1, t, false);
  ASSERT_EQ(c.online_transitions(), 5u);
  EXPECT_EQ(c.evict_oldest_online(5), 0u);  // at the capacity: nothing leaves
  // To 3: record 0 leaves (A's 0->1 with it: 4 left), then record 1 (1->2: 3 left); the demo
  // records between are skipped. A's step 2 stays without its o: no longer a transition.
  EXPECT_EQ(c.evict_oldest_online(3), 2u);
  EXPECT_EQ(c.size(), 8u);
  EXPECT_EQ(c.online_records(), 5u);
  EXPECT_EQ(c.online_transitions(), 3u);
  EXPECT_EQ(c.n_transitions(), 5u);  // + the demo's 2
  EXPECT_EQ(id_of(c, 1, 1, 0), -1);
  EXPECT_EQ(id_of(c, 1, 1, 1), -1);
  EXPECT_EQ(c.record(c.find({1, 1, 2})).prev, -1);
  EXPECT_EQ(c.record(c.find({1, 1, 3})).prev, c.find({1, 1, 2}));
  // Every kept key finds its own view and action after the move.
  const int want[][3] = {{0, 9, 0}, {0, 9, 1}, {0, 9, 2}, {1, 1, 2}, {1, 1, 3}, {2, 1, 0}, {2, 1, 1}, {2, 1, 2}};
  const int ids[] = {2, 3, 4, 5, 6, 7, 8, 9};
  for (int k = 0; k < 8; ++k) {
    EXPECT_EQ(id_of(c, want[k][0], want[k][1], want[k][2]), ids[k]) << k;
    const float action = want[k][2] > 0 ? float(ids[k]) : 0.f;  // a step 0 has no action
    EXPECT_EQ(*c.action(c.find({want[k][0], want[k][1], want[k][2]})), action) << k;
  }
  for (const int64_t t : c.transitions()) EXPECT_GE(c.record(t).prev, 0);
  const auto demos = c.demos();
  ASSERT_EQ(demos.size(), 1u);
  ASSERT_EQ(demos[0].length(), 2);
  for (int t = 0; t <= 2; ++t) EXPECT_EQ(demos[0].records[size_t(t)], c.find({0, 9, t}));
  // New records link to the kept ones as before.
  add(c, 10, 2, 1, 3, false);
  EXPECT_EQ(c.record(c.find({2, 1, 3})).prev, c.find({2, 1, 2}));
  EXPECT_EQ(c.online_transitions(), 4u);
  // Down to 0: A 2-3 and B 0-2 leave; B's step 3, without its o, holds no transition and stays.
  EXPECT_EQ(c.evict_oldest_online(0), 5u);
  EXPECT_EQ(c.size(), 4u);
  EXPECT_EQ(c.online_records(), 1u);
  EXPECT_EQ(id_of(c, 2, 1, 3), 10);
  EXPECT_EQ(c.n_transitions(), 2u);
  EXPECT_EQ(c.demos().size(), 1u);
}

INSTANTIATE_TEST_SUITE_P(FloatsAndBytes, FeatureCacheFifo, ::testing::Bool());

TEST(FeatureCache, TheEmbedderDropsTheOldestAtARoundsStart) {
  EmbedderOptions o;
  o.features.kind = "state";
  o.features.state_dim = 2;
  o.model.action_dim = 2;
  o.model.hidden = {8};
  o.train.batch = 8;
  o.train.max_iters = o.train.min_iters = 5;
  o.embed_every = 40;
  o.capacity = 30;
  o.min_spread = 0;
  Embedder e(o);
  const float a[2] = {0.1f, -0.1f};
  auto add_episode = [&](int actor, int ep, int steps, bool demo) {
    for (int t = 0; t <= steps; ++t) {
      const float s[2] = {0.1f * float(t), float(ep)};
      e.add_record({actor, ep, t}, ObservationView{0, 0, 0, nullptr, s, 2}, a, 2, demo, false, true);
    }
  };
  add_episode(9, 0, 5, true);
  for (int ep = 0; ep < 4; ++ep) add_episode(0, ep, 10, false);  // 40 online transitions: a round is due
  EXPECT_EQ(e.cache().online_transitions(), 40u);
  while (!e.work(100)) {
  }
  // 30 kept: episode 0's steps 0-9 left (each took one transition), its step 10 stays without
  // its o; the demo stayed.
  EXPECT_EQ(e.evicted_records(), 10);
  EXPECT_EQ(e.cache().online_transitions(), 30u);
  EXPECT_EQ(e.cache().find({0, 0, 9}), -1);
  ASSERT_GE(e.cache().find({0, 0, 10}), 0);
  EXPECT_EQ(e.cache().record(e.cache().find({0, 0, 10})).prev, -1);
  EXPECT_GE(e.cache().find({0, 1, 0}), 0);
  EXPECT_EQ(e.cache().demos().size(), 1u);
  EXPECT_EQ(e.relabel().size(), 35u);  // a bonus for each cached transition: 30 online + 5 demo
}

}  // namespace
}  // namespace lane::embedder
