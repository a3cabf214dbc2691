// ReplayStore without LCM: stitching, dedup and acks, FIFO with demos kept, demo fraction,
// PER sampling and updates, annealing, bonuses, restart recovery, malformed records.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>
#include <set>

#include "replay/replay_store.h"
#include "replay/sampler.h"
#include "tests/replay/test_util.h"

namespace lane::replay {
namespace {

using testing::fresh_db;
using testing::rec;
using testing::small_options;

int64_t tuple_of(const ReplayStore& s, int32_t actor, int64_t ep, int32_t step) {
  int64_t id = s.index().find(RecordKey{actor, ep, step});
  return id >= 0 && s.index().tuple(id) ? id : -1;
}

TEST(ReplayStore, StitchesConsecutiveRecordsInAnyOrder) {
  ReplayStore s(small_options(fresh_db()));
  // Episode 0 in order, episode 1 with step 2 before step 1; step 0 alone makes no tuple.
  for (int k : {0, 1, 2, 3}) s.submit(rec(1, 0, k));
  s.submit(rec(1, 1, 0));
  s.commit();
  EXPECT_EQ(s.index().tuples(), 3u);
  s.submit(rec(1, 1, 2));
  s.commit();
  EXPECT_EQ(s.index().tuples(), 3u);  // (1,1,2) waits for step 1
  s.submit(rec(1, 1, 1));
  s.commit();
  EXPECT_EQ(s.index().tuples(), 5u);
  // Tuple reaching (1,0,2): o = record step 1, a/r/flags of record step 2.
  int64_t t = tuple_of(s, 1, 0, 2);
  ASSERT_GE(t, 0);
  EXPECT_EQ(s.index().tuple(t)->prev_id, s.index().find(RecordKey{1, 0, 1}));
  EXPECT_EQ(tuple_of(s, 1, 0, 0), -1);

  batch_request_t q{};
  q.size = 100;
  q.mode = batch_request_t::MODE_SCAN;
  q.scan_after_id = 0;
  Batch b;
  std::string err;
  ASSERT_TRUE(s.build_batch(q, &b, &err)) << err;
  ASSERT_EQ(b.size(), 5u);
  EXPECT_TRUE(b.scan_end);
  const size_t ib = b.image_bytes();
  EXPECT_EQ(ib, 2u * 4 * 4 * 3);
  for (size_t i = 0; i < b.size(); ++i) {
    EXPECT_TRUE(check_synthetic_images(&b.obs[i * ib], ib, b.actor_id[i], b.episode_id[i], b.step[i] - 1));
    EXPECT_TRUE(check_synthetic_images(&b.next_obs[i * ib], ib, b.actor_id[i], b.episode_id[i], b.step[i]));
    EXPECT_FLOAT_EQ(b.actions[i * 3 + 1], synthetic_action(b.step[i], 1));
    EXPECT_FLOAT_EQ(b.proprio[i * 2], float(b.step[i] - 1));  // proprio of o = step - 1
    EXPECT_FLOAT_EQ(b.next_proprio[i * 2 + 1], float(b.step[i]) + 0.5f);
    EXPECT_FLOAT_EQ(b.reward[i], -1.0f);
    EXPECT_EQ(b.weights[i], 1.0f);
    if (i) {
      EXPECT_GT(b.ids[i], b.ids[i - 1]);  // id order
    }
  }
}

TEST(ReplayStore, NoTupleAcrossAnEpisodeEnd) {
  ReplayStore s(small_options(fresh_db()));
  for (int k = 0; k < 5; ++k) s.submit(rec(1, 0, k, 5));  // step 4 truncated
  transition_t bogus = rec(1, 0, 5, 10);
  bogus.record_seq = 5;
  s.submit(bogus);
  s.commit();
  EXPECT_EQ(s.index().tuples(), 4u);
  int64_t last = tuple_of(s, 1, 0, 4);
  ASSERT_GE(last, 0);
  EXPECT_TRUE(s.index().record(last)->truncated);
  EXPECT_FALSE(s.index().record(last)->terminal);
}

TEST(ReplayStore, DedupAndAckOnlyAfterCommit) {
  ReplayStore s(small_options(fresh_db()));
  EXPECT_EQ(s.submit(rec(1, 0, 0, 5, false, 0)), ReplayStore::Submit::kQueued);
  EXPECT_EQ(s.submit(rec(1, 0, 1, 5, false, 1)), ReplayStore::Submit::kQueued);
  EXPECT_EQ(s.submit(rec(1, 0, 1, 5, false, 1)), ReplayStore::Submit::kDuplicate);  // queued twice
  EXPECT_EQ(s.submit(rec(1, 0, 3, 5, false, 3)), ReplayStore::Submit::kQueued);
  ASSERT_EQ(s.acks().size(), 1u);
  EXPECT_EQ(s.acks()[0].acked_seq, -1);  // nothing durable yet
  s.commit();
  EXPECT_EQ(s.acks()[0].acked_seq, 1);  // seq 2 missing
  EXPECT_EQ(s.submit(rec(1, 0, 0, 5, false, 0)), ReplayStore::Submit::kDuplicate);  // resend of acked
  EXPECT_EQ(s.submit(rec(1, 0, 2, 5, false, 2)), ReplayStore::Submit::kQueued);
  EXPECT_EQ(s.submit(rec(1, 0, 3, 5, false, 3)), ReplayStore::Submit::kDuplicate);  // stored, above ack
  s.commit();
  EXPECT_EQ(s.acks()[0].acked_seq, 3);
  EXPECT_EQ(s.counters().duplicates, 3u);
  EXPECT_EQ(s.records().count(), 4);
  EXPECT_EQ(s.tracker().gap_seqs(), 1u);
}

TEST(ReplayStore, FifoEvictsOldestOnlineAndKeepsDemos) {
  ReplayOptions o = small_options(fresh_db());
  o.capacity = 5;
  ReplayStore s(o);
  for (int k = 0; k < 4; ++k) s.submit(rec(9, 0, k, 4, true));  // 3 demo tuples
  s.commit();
  for (int64_t ep : {1, 2})
    for (int k = 0; k < 5; ++k) s.submit(rec(1, ep, k, 5));  // 4 + 4 online tuples (A, B)
  s.commit();
  EXPECT_EQ(s.index().demo_set().size(), 3u);
  EXPECT_EQ(s.index().online_set().size(), 5u);
  EXPECT_EQ(s.counters().evicted_tuples, 3u);  // A1, A2, A3
  for (int k = 1; k <= 3; ++k) EXPECT_EQ(tuple_of(s, 1, 1, k), -1);
  EXPECT_GE(tuple_of(s, 1, 1, 4), 0);
  for (int k = 1; k <= 4; ++k) EXPECT_GE(tuple_of(s, 1, 2, k), 0);
  for (int k = 1; k <= 3; ++k) EXPECT_GE(tuple_of(s, 9, 0, k), 0);
  // Records A0, A1, A2 are needed by no tuple: deleted. A3 is o of A4. 4 demo + A3, A4 + B0..B4.
  EXPECT_EQ(s.records().count(), 11);
  EXPECT_EQ(s.records().count(true), 4);
  // Many more online episodes: demos still all there.
  for (int64_t ep = 3; ep < 10; ++ep)
    for (int k = 0; k < 5; ++k) s.submit(rec(1, ep, k, 5));
  s.commit();
  EXPECT_EQ(s.index().demo_set().size(), 3u);
  EXPECT_EQ(s.index().online_set().size(), 5u);
  EXPECT_EQ(s.records().count(true), 4);
}

TEST(ReplayStore, BatchHoldsFloorOfDemoFraction) {
  ReplayStore s(small_options(fresh_db()));
  for (int k = 0; k < 5; ++k) s.submit(rec(9, 0, k, 5, true));
  for (int64_t ep = 1; ep < 5; ++ep)
    for (int k = 0; k < 5; ++k) s.submit(rec(1, ep, k, 5));
  s.commit();
  for (float p : {0.0f, 0.15f, 0.25f, 0.5f, 1.0f}) {
    for (int size : {10, 128}) {
      batch_request_t q{};
      q.size = size;
      q.demo_fraction = p;
      q.mode = batch_request_t::MODE_UNIFORM;
      Batch b;
      std::string err;
      ASSERT_TRUE(s.build_batch(q, &b, &err));
      ASSERT_EQ(b.size(), size_t(size));
      // Demo tuples come only from the demo draw here (online tuples are not demos): exact.
      EXPECT_EQ(b.demo_count(), int(std::ceil(size * double(p) - 1e-6))) << "p " << p << " B " << size;
      for (size_t i = 0; i < b.size(); ++i) EXPECT_EQ(b.is_demo[i], b.actor_id[i] == 9);
    }
  }
}

TEST(ReplayStore, PrioritizedStratifiedSamplingAndWeights) {
  ReplayOptions o = small_options(fresh_db());
  o.per_alpha = 1.0;  // leaf = priority
  o.per_beta = 0.5;
  o.per_eps = 0.0;
  ReplayStore s(o);
  for (int k = 0; k < 3; ++k) s.submit(rec(1, 0, k, 3));  // two online tuples
  s.commit();
  int64_t t1 = tuple_of(s, 1, 0, 1), t2 = tuple_of(s, 1, 0, 2);
  priority_update_t u{};
  u.n = 2;
  u.tuple_id = {t1, t2};
  u.priority = {-1.0f, 3.0f};  // |delta|
  s.apply_priorities(u);
  // Stratified over total 4 with 4 draws: segments [0,1) -> leaf 1 (t1), [1,4) -> leaf 3 (t2).
  batch_request_t q{};
  q.size = 4;
  q.demo_fraction = 0;
  q.mode = batch_request_t::MODE_PRIORITIZED;
  Batch b;
  std::string err;
  ASSERT_TRUE(s.build_batch(q, &b, &err));
  ASSERT_EQ(b.size(), 4u);
  EXPECT_EQ(b.ids, (std::vector<int64_t>{t1, t2, t2, t2}));
  // w = (2 * P)^-0.5: sqrt 2 and 1/sqrt 1.5, normalised by the max: 1 and 0.57735
  EXPECT_NEAR(b.weights[0], 1.0, 1e-6);
  for (int i = 1; i < 4; ++i) EXPECT_NEAR(b.weights[i], 0.5773503, 1e-6);
  // alpha 0.6: leaf of |delta| = 2 is 2^0.6
  ReplayOptions o2 = small_options(fresh_db());
  o2.per_eps = 0;
  ReplayStore s2(o2);
  for (int k = 0; k < 2; ++k) s2.submit(rec(1, 0, k, 3));
  s2.commit();
  int64_t t = tuple_of(s2, 1, 0, 1);
  u.n = 1;
  u.tuple_id = {t};
  u.priority = {2.0f};
  s2.apply_priorities(u);
  EXPECT_NEAR(s2.index().online_set().tree().total(), 1.5157166, 1e-6);
  EXPECT_DOUBLE_EQ(s2.index().tuple(t)->priority, 2.0);
}

TEST(ReplayStore, NewTuplesGetTheMaxPriority) {
  ReplayOptions o = small_options(fresh_db());
  o.per_alpha = 1.0;
  o.per_eps = 0;
  ReplayStore s(o);
  for (int k = 0; k < 2; ++k) s.submit(rec(1, 0, k, 5));
  s.commit();
  priority_update_t u{};
  u.n = 1;
  u.tuple_id = {tuple_of(s, 1, 0, 1)};
  u.priority = {5.0f};
  s.apply_priorities(u);
  s.submit(rec(1, 0, 2, 5));
  s.commit();
  EXPECT_DOUBLE_EQ(s.index().tuple(tuple_of(s, 1, 0, 2))->priority, 5.0);
  EXPECT_DOUBLE_EQ(s.index().online_set().tree().total(), 10.0);
}

TEST(ReplayStore, DemoFractionAnnealsOverOnlineTuples) {
  ReplayOptions o = small_options(fresh_db());
  o.anneal_from = 0.75;
  o.demo_fraction = 0.25;
  o.anneal_steps = 10;
  ReplayStore s(o);
  EXPECT_DOUBLE_EQ(s.current_demo_fraction(), 0.75);
  for (int k = 0; k < 4; ++k) s.submit(rec(9, 0, k, 4, true));  // demos do not count
  for (int k = 0; k < 6; ++k) s.submit(rec(1, 0, k, 6));        // 5 online tuples
  s.commit();
  EXPECT_EQ(s.online_ingested(), 5);
  EXPECT_DOUBLE_EQ(s.current_demo_fraction(), 0.5);  // 0.75 + (0.25 - 0.75) * 5/10
  batch_request_t q{};
  q.size = 20;
  q.demo_fraction = -1;  // the replay's annealed value
  Batch b;
  std::string err;
  ASSERT_TRUE(s.build_batch(q, &b, &err));
  EXPECT_FLOAT_EQ(b.demo_fraction, 0.5f);
  EXPECT_EQ(b.demo_count(), 10);
  for (int64_t ep = 1; ep < 3; ++ep)
    for (int k = 0; k < 6; ++k) s.submit(rec(1, ep, k, 6));
  s.commit();
  EXPECT_DOUBLE_EQ(s.current_demo_fraction(), 0.25);
}

// LANE_BONUS of one model for steps of one episode.
bonus_t bonus_msg(int64_t version, int32_t actor, int64_t episode, std::vector<int32_t> steps,
                  std::vector<float> values) {
  bonus_t m{};
  m.model_version = version;
  m.n = int32_t(steps.size());
  m.actor_id.assign(steps.size(), actor);
  m.episode_id.assign(steps.size(), episode);
  m.step = std::move(steps);
  m.bonus = std::move(values);
  return m;
}

TEST(ReplayStore, BonusAddsToRewardAndKeepsNewestModel) {
  std::string path = fresh_db();
  {
    ReplayStore s(small_options(path));
    for (int k = 0; k < 3; ++k) s.submit(rec(1, 0, k, 5));
    s.commit();
    s.apply_bonus(bonus_msg(2, 1, 0, {2, 3}, {0.25f, 0.5f}));  // (1,0,3) not stored yet: applied when it arrives
    s.apply_bonus(bonus_msg(1, 1, 0, {2}, {0.9f}));              // older model, late
    EXPECT_EQ(s.counters().bonuses_stale, 1u);
    s.submit(rec(1, 0, 3, 5));
    s.commit();
  }
  ReplayStore s(small_options(path));  // bonuses survive a restart
  batch_request_t q{};
  q.size = 10;
  q.mode = batch_request_t::MODE_SCAN;
  Batch b;
  std::string err;
  ASSERT_TRUE(s.build_batch(q, &b, &err));
  ASSERT_EQ(b.size(), 3u);
  EXPECT_EQ(b.step, (std::vector<int32_t>{1, 2, 3}));
  EXPECT_FLOAT_EQ(b.bonus[0], 0.0f);  // no bonus yet
  EXPECT_FLOAT_EQ(b.reward_dense[0], -1.0f);
  EXPECT_FLOAT_EQ(b.reward_dense[1], -0.75f);
  EXPECT_FLOAT_EQ(b.reward_dense[2], -0.5f);
  EXPECT_FLOAT_EQ(b.reward[2], -1.0f);
  EXPECT_EQ(b.bonus_version, 2);
}

// replay.page_size applies to a new file, set before WAL mode (no later journal-mode switch that
// a reader holding the file open would make fail), and leaves an existing file as it is.
TEST(ReplayStore, NewFileGetsTheConfiguredPageSize) {
  auto page_size = [](Db& db) {
    Stmt s = db.prepare("PRAGMA page_size");
    s.step();
    return s.col_int(0);
  };
  ReplayOptions o = small_options(fresh_db());
  o.page_size = 32768;
  {
    Db reader_first(o.db_path + ".other");  // an unrelated file keeps SQLite's default
    EXPECT_EQ(page_size(reader_first), 4096);
  }
  {
    ReplayStore s(o);
    EXPECT_EQ(page_size(s.records().db()), 32768);
    s.submit(rec(1, 0, 0));
    s.commit();
    Db reader(o.db_path);  // a second connection while the store is open
    EXPECT_EQ(page_size(reader), 32768);
  }
  o.page_size = 8192;  // reopening with another setting changes nothing
  ReplayStore again(o);
  EXPECT_EQ(page_size(again.records().db()), 32768);
  EXPECT_EQ(again.records().count(), 1);
}

// MODE_SCAN_STALE: keys only, the tuples whose bonus is missing or from a model older than asked.
TEST(ReplayStore, StaleScanListsTuplesWithoutACurrentBonusKeysOnly) {
  ReplayStore s(small_options(fresh_db()));
  for (int k = 0; k < 5; ++k) s.submit(rec(1, 0, k, 5));  // tuples reaching steps 1..4
  s.commit();
  s.apply_bonus(bonus_msg(2, 1, 0, {1, 2}, {0.25f, 0.5f}));
  s.apply_bonus(bonus_msg(1, 1, 0, {3}, {0.1f}));
  auto stale = [&](int64_t below, int64_t after, int size, bool* end) {
    batch_request_t q{};
    q.size = size;
    q.mode = batch_request_t::MODE_SCAN_STALE;
    q.bonus_below = below;
    q.scan_after_id = after;
    Batch b;
    std::string err;
    EXPECT_TRUE(s.build_batch(q, &b, &err)) << err;
    *end = b.scan_end;
    return b;
  };
  bool end = false;
  Batch b = stale(2, 0, 10, &end);  // step 3 has model 1's bonus, step 4 none
  EXPECT_EQ(b.step, (std::vector<int32_t>{3, 4}));
  EXPECT_TRUE(end);
  EXPECT_EQ(b.image_bytes(), 0u);  // keys only
  EXPECT_TRUE(b.obs.empty());
  EXPECT_EQ(b.action_dim, 0);
  EXPECT_EQ(b.actor_id, (std::vector<int32_t>{1, 1}));
  EXPECT_EQ(stale(1, 0, 10, &end).step, (std::vector<int32_t>{4}));  // only the unbonused one
  EXPECT_EQ(stale(3, 0, 10, &end).step, (std::vector<int32_t>{1, 2, 3, 4}));
  // Pages: one stale tuple at a time, after the last id returned.
  Batch p1 = stale(2, 0, 1, &end);
  ASSERT_EQ(p1.size(), 1u);
  EXPECT_FALSE(end);
  Batch p2 = stale(2, p1.ids[0], 1, &end);
  EXPECT_EQ(p2.step, (std::vector<int32_t>{4}));
  EXPECT_TRUE(end);
  EXPECT_TRUE(stale(2, p2.ids[0], 1, &end).ids.empty());
}

TEST(ReplayStore, CountsOnlineStepsPerActorOverEvictionAndRestart) {
  std::string path = fresh_db();
  {
    ReplayOptions o = small_options(path);
    o.capacity = 3;
    ReplayStore s(o);
    for (int k = 0; k < 4; ++k) s.submit(rec(9, 0, k, 4, true));  // demos: not online steps
    for (int k = 0; k < 5; ++k) s.submit(rec(1, 0, k, 5));        // actor 1: 4 transitions
    for (int k = 0; k < 3; ++k) s.submit(rec(2, 0, k, 3));        // actor 2: 2 transitions
    s.commit();
    EXPECT_EQ(s.online_ingested(1), 4);
    EXPECT_EQ(s.online_ingested(2), 2);
    EXPECT_EQ(s.online_ingested(9), 0);
    EXPECT_EQ(s.online_ingested(), 6);
    EXPECT_EQ(s.index().online_set().size(), 3u);  // evicted tuples still count as steps taken
  }
  ReplayStore s(small_options(path));  // the counts are durable
  EXPECT_EQ(s.online_ingested(1), 4);
  EXPECT_EQ(s.online_ingested(2), 2);
  EXPECT_EQ(s.online_ingested(), 6);
}

TEST(ReplayStore, RestartCarriesOnWithTheSameContents) {
  std::string path = fresh_db();
  int64_t prio_tuple = -1;
  {
    ReplayStore s(small_options(path));
    for (int k = 0; k < 4; ++k) s.submit(rec(9, 0, k, 4, true, k, 5));
    for (int k = 0; k < 5; ++k) s.submit(rec(1, 0, k, 5, false, k, 7));
    s.commit();
    prio_tuple = tuple_of(s, 1, 0, 3);
    priority_update_t u{};
    u.n = 1;
    u.tuple_id = {prio_tuple};
    u.priority = {4.0f};
    s.apply_priorities(u);
    s.commit();                               // writes the dirty priority
    s.submit(rec(1, 1, 0, 5, false, 5, 7));
    s.submit(rec(1, 1, 1, 5, false, 6, 7));  // never committed (as after kill -9)
  }
  ReplayStore s(small_options(path));
  EXPECT_EQ(s.index().records(), 9u);  // the 2 uncommitted records are gone, and were never acked
  EXPECT_EQ(s.index().demo_set().size(), 3u);
  EXPECT_EQ(s.index().online_set().size(), 4u);
  EXPECT_EQ(s.tracker().acked(1, 7), 4);
  EXPECT_EQ(s.tracker().acked(9, 5), 3);
  EXPECT_NEAR(s.index().tuple(prio_tuple)->priority, 4.0, 1e-5);
  EXPECT_EQ(s.online_ingested(), 4);
  EXPECT_EQ(s.submit(rec(1, 0, 2, 5, false, 2, 7)), ReplayStore::Submit::kDuplicate);
  EXPECT_EQ(s.submit(rec(1, 0, 4, 5, false, 4, 3)), ReplayStore::Submit::kStale);  // older epoch
  EXPECT_EQ(s.submit(rec(1, 1, 0, 5, false, 5, 7)), ReplayStore::Submit::kQueued);
  s.commit();
  EXPECT_EQ(s.tracker().acked(1, 7), 5);
}

TEST(ReplayStore, MalformedRecordsAreRejectedCountedAndAcked) {
  ReplayStore s(small_options(fresh_db()));
  transition_t r = rec(1, 0, 0, 5, false, 0);
  r.images.pop_back();  // image_bytes no longer matches
  EXPECT_EQ(s.submit(r), ReplayStore::Submit::kRejected);
  r = rec(1, 0, 0, 5, false, 1);
  r.height = 8;  // consistent record, wrong size for this store
  r.image_bytes = 2 * 8 * 4 * 3;
  r.images.resize(r.image_bytes);
  EXPECT_EQ(s.submit(r), ReplayStore::Submit::kRejected);
  r = rec(1, 0, 1, 5, false, 2);
  r.reward = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(s.submit(r), ReplayStore::Submit::kRejected);
  r = rec(1, 0, 1, 5, false, 3);
  r.action[2] = std::numeric_limits<float>::infinity();
  EXPECT_EQ(s.submit(r), ReplayStore::Submit::kRejected);
  r = rec(1, 0, 1, 5, false, 4);
  r.proprio[0] = -std::numeric_limits<float>::infinity();
  EXPECT_EQ(s.submit(r), ReplayStore::Submit::kRejected);
  r = rec(1, 0, 1, 5, false, 5);
  r.action.pop_back();  // action_dim says 3, 2 values
  EXPECT_EQ(s.submit(r), ReplayStore::Submit::kRejected);
  EXPECT_EQ(s.submit(rec(1, 0, 0, 5, false, 6, 2)), ReplayStore::Submit::kQueued);  // new epoch 2
  EXPECT_EQ(s.submit(rec(1, 0, 1, 5, false, 7, 1)), ReplayStore::Submit::kStale);   // epoch 1 is stale now
  s.commit();
  const auto& c = s.counters();
  EXPECT_EQ(c.rejected_image, 2u);
  EXPECT_EQ(c.rejected_non_finite, 3u);
  EXPECT_EQ(c.rejected_action, 1u);
  EXPECT_EQ(c.rejected_stale_epoch, 1u);
  EXPECT_EQ(c.rejected(), 7u);
  EXPECT_EQ(s.records().count(), 1);
  EXPECT_EQ(s.tracker().acked(1, 1), 5);  // rejected for good: acked so the actor stops resending
  EXPECT_EQ(s.tracker().acked(1, 2), -1); // seq 6 stored but 0..5 of epoch 2 never came
}

// A store file cut short or with a page overwritten is refused at start with one line.
TEST(ReplayStore, CorruptedOrTruncatedFileIsRefusedAtStart) {
  const std::string path = fresh_db();
  {
    ReplayStore s(small_options(path));
    for (int ep = 0; ep < 40; ++ep)
      for (int k = 0; k < 10; ++k) s.submit(rec(1, ep, k));
    s.commit();
  }
  {
    Db db(path);
    db.exec("PRAGMA wal_checkpoint(TRUNCATE)");
  }
  auto bytes = [&] {
    std::ifstream f(path, std::ios::binary);
    return std::vector<char>((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  }();
  ASSERT_GT(bytes.size(), 16384u);
  auto expect_refused = [&](const std::vector<char>& content, const std::string& what) {
    const std::string p = fresh_db();
    std::ofstream(p, std::ios::binary).write(content.data(), std::streamsize(content.size()));
    try {
      ReplayStore s(small_options(p));
      ADD_FAILURE() << what << ": opened";
    } catch (const StorageError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find(p), std::string::npos) << m;
      EXPECT_NE(m.find("move it away"), std::string::npos) << m;
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    }
  };
  expect_refused(std::vector<char>(bytes.begin(), bytes.begin() + std::ptrdiff_t(bytes.size() / 2)), "truncated");
  // A page's b-tree header overwritten (SQLite keeps no checksums: garbage inside a blob's
  // bytes is not found by quick_check, a broken page structure is).
  const size_t page = (size_t(uint8_t(bytes[16])) << 8 | uint8_t(bytes[17])) == 1
                          ? 65536 : (size_t(uint8_t(bytes[16])) << 8 | uint8_t(bytes[17]));
  ASSERT_GT(bytes.size() / page, 3u);
  auto garbled = bytes;
  const size_t at = (bytes.size() / page / 2) * page;
  for (size_t i = at; i < at + 64; ++i) garbled[i] = char(0xff);
  expect_refused(garbled, "a page header overwritten");
  expect_refused(std::vector<char>(4096, 'x'), "not a database");
  ReplayStore intact(small_options(path));  // the original still opens
  EXPECT_GT(intact.index().records(), 0u);
}

}  // namespace
}  // namespace lane::replay
