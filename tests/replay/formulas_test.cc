// Hand-checkable numbers for the replay's formulas: sum tree, PER leaves and weights, demo
// count, annealing, and the sequence tracker behind LANE_ACK.
#include <gtest/gtest.h>

#include "replay/per_math.h"
#include "replay/seq_tracker.h"
#include "replay/sum_tree.h"

namespace lane::replay {
namespace {

TEST(SumTree, PrefixSearchSkipsEmptyLeaves) {
  SumTree t;
  t.set(0, 1);
  t.set(1, 0);
  t.set(2, 3);
  t.set(3, 2);
  EXPECT_DOUBLE_EQ(t.total(), 6);
  EXPECT_EQ(t.find(0.0), 0u);
  EXPECT_EQ(t.find(0.99), 0u);
  EXPECT_EQ(t.find(1.0), 2u);  // leaf 1 has weight 0
  EXPECT_EQ(t.find(3.99), 2u);
  EXPECT_EQ(t.find(4.0), 3u);
  EXPECT_EQ(t.find(5.99), 3u);
  t.set(5, 4);  // grows to 8 leaves, keeps the old ones
  EXPECT_DOUBLE_EQ(t.total(), 10);
  EXPECT_EQ(t.find(6.5), 5u);
  EXPECT_DOUBLE_EQ(t.get(2), 3);
}

TEST(PerMath, LeafAndWeight) {
  // p = (|delta| + eps)^alpha: (0.5 + 0)^0.6 = 0.659754
  EXPECT_NEAR(per_leaf(-0.5, 0.6, 0.0), 0.6597540, 1e-6);
  EXPECT_NEAR(per_leaf(1.0, 0.6, 1.0), std::pow(2.0, 0.6), 1e-12);  // 1.515717
  // leaves {1, 3}: P = 0.25, 0.75; N = 2, beta = 0.5: w = (2 * 0.25)^-0.5 = sqrt 2, (1.5)^-0.5
  EXPECT_NEAR(per_weight(1, 4, 2, 0.5), 1.4142136, 1e-6);
  EXPECT_NEAR(per_weight(3, 4, 2, 0.5), 0.8164966, 1e-6);
  // beta 0.4, uniform priorities: N * 1/N = 1 -> weight 1
  EXPECT_DOUBLE_EQ(per_weight(2, 20, 10, 0.4), 1.0);
}

TEST(PerMath, DemoCountIsFloor) {
  EXPECT_EQ(demo_count(128, 0.15), 20);  // 19.2: at least 15%
  EXPECT_EQ(demo_count(128, 0.25), 32);  // exact
  EXPECT_EQ(demo_count(10, 0.25), 3);    // 2.5
  EXPECT_EQ(demo_count(128, 0.2f), 26);  // 25.6 (float 0.2 = 0.2000000030)
  EXPECT_EQ(demo_count(100, 0.2f), 20);  // 20.0000003: not 21
  EXPECT_EQ(demo_count(128, 0.01), 2);   // 1.28
  EXPECT_EQ(demo_count(7, 0.0), 0);
  EXPECT_EQ(demo_count(7, 1.0), 7);
}

TEST(PerMath, AnnealingIsLinearThenFlat) {
  EXPECT_DOUBLE_EQ(annealed_fraction(0.75, 0.25, 0, 100), 0.75);
  EXPECT_DOUBLE_EQ(annealed_fraction(0.75, 0.25, 50, 100), 0.5);
  EXPECT_DOUBLE_EQ(annealed_fraction(0.75, 0.25, 20, 100), 0.65);
  EXPECT_DOUBLE_EQ(annealed_fraction(0.75, 0.25, 100, 100), 0.25);
  EXPECT_DOUBLE_EQ(annealed_fraction(0.75, 0.25, 1000, 100), 0.25);
  EXPECT_DOUBLE_EQ(annealed_fraction(0.75, 0.25, 10, 0), 0.25);
}

TEST(SeqTracker, AckIsHighestContiguous) {
  SeqTracker t;
  EXPECT_EQ(t.check_epoch(1, 100), SeqTracker::EpochCheck::kNew);
  EXPECT_EQ(t.acked(1, 100), -1);
  EXPECT_TRUE(t.mark(1, 100, 0));
  EXPECT_TRUE(t.mark(1, 100, 1));
  EXPECT_TRUE(t.mark(1, 100, 4));  // 2, 3 missing: a hole of 2
  EXPECT_EQ(t.acked(1, 100), 1);
  EXPECT_EQ(t.missing(), 2);
  EXPECT_EQ(t.gap_seqs(), 2u);
  EXPECT_FALSE(t.mark(1, 100, 1));  // duplicate
  EXPECT_FALSE(t.mark(1, 100, 4));
  EXPECT_TRUE(t.mark(1, 100, 3));
  EXPECT_EQ(t.acked(1, 100), 1);
  EXPECT_TRUE(t.mark(1, 100, 2));
  EXPECT_EQ(t.acked(1, 100), 4);
  EXPECT_EQ(t.missing(), 0);
  EXPECT_TRUE(t.handled(1, 100, 3));
  EXPECT_FALSE(t.handled(1, 100, 5));
}

TEST(SeqTracker, OlderEpochIsStaleNewerReplacesIt) {
  SeqTracker t;
  t.check_epoch(7, 200);
  EXPECT_EQ(t.check_epoch(7, 200), SeqTracker::EpochCheck::kCurrent);
  EXPECT_EQ(t.check_epoch(7, 150), SeqTracker::EpochCheck::kStale);
  EXPECT_EQ(t.check_epoch(7, 300), SeqTracker::EpochCheck::kNew);
  EXPECT_EQ(t.check_epoch(7, 200), SeqTracker::EpochCheck::kStale);
  t.mark(7, 300, 0);
  auto acks = t.acks();
  ASSERT_EQ(acks.size(), 1u);  // newest epoch only
  EXPECT_EQ(acks[0].actor_epoch, 300);
  EXPECT_EQ(acks[0].acked_seq, 0);
  t.restore(8, 50, 9);
  EXPECT_EQ(t.acked(8, 50), 9);
  EXPECT_TRUE(t.handled(8, 50, 0));
}

}  // namespace
}  // namespace lane::replay
