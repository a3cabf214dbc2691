// LearnerService in-process over the in-memory bus, with a fake replay answering batch requests.
#include <gtest/gtest.h>

#include <cstdio>

#include "core/channels.h"
#include "core/heartbeat.h"
#include "core/policy.h"
#include "core/policy_transfer.h"
#include "core/transport.h"
#include "learner/service.h"
#include "test_util.h"

namespace lane::learner {
namespace {

struct FakeReplay {
  FakeReplay(Node& n, const PolicySpec& s) : node(n), spec(s) {
    node.subscribe<batch_request_t>(channel::kBatchRequest, [this](const batch_request_t& q) { on(q); }, 64);
  }
  void on(const batch_request_t& q) {
    if (q.n_missing > 0) return;
    Batch b = testing::random_batch(spec, q.size, uint32_t(q.request_id));
    b.request_id = q.request_id;
    b.demo_fraction = 0.25f;
    for (int i = 0; i < q.size; ++i) b.is_demo[size_t(i)] = i < (short_demos ? 1 : q.size / 4);
    if (poison_next) b.reward_dense[0] = std::nanf(""), poison_next = false;
    auto bytes = encode_batch(b);
    batch_chunk_t c;
    c.client = q.client;
    c.request_id = q.request_id;
    auto r = chunk_ranges(bytes.size(), 4000);
    c.count = int32_t(r.size());
    c.total_size = int64_t(bytes.size());
    for (size_t i = 0; i < r.size(); ++i) {
      c.index = int32_t(i);
      c.data.assign(bytes.begin() + r[i].first, bytes.begin() + r[i].second);
      c.size = int32_t(c.data.size());
      node.publish(channel::kBatch, c);
    }
  }
  Node& node;
  PolicySpec spec;
  bool poison_next = false, short_demos = false;
};

TEST(LearnerService, UtdGateBadBatchesPolicyAndResume) {
  const std::string path = ::testing::TempDir() + "/learner_service_test.db";
  std::remove(path.c_str());
  SacConfig c = testing::pixel_config();
  LearnerOptions o;
  o.publish_every = 2;
  o.checkpoint_every = 0;
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport tl(bus), tr(bus), ta(bus);
  Node ln(tl, "learner"), rn(tr, "replay"), an(ta, "actor-0");
  FakeReplay replay(rn, c.spec);
  PolicyReceiver receiver(an, std::nullopt);
  auto spin = [&](LearnerService& s, int n) {
    for (int i = 0; i < n; ++i) {
      s.iterate(0);
      rn.spin_once(0);
    }
  };
  {
    Db db(path);
    LearnerService s(ln, db, c, o, std::nullopt);
    EXPECT_FALSE(s.resumed());
    an.spin_once(0);
    auto first = receiver.take();  // published on start
    ASSERT_TRUE(first.has_value());
    EXPECT_EQ(first->first, 0);
    spin(s, 50);
    EXPECT_EQ(s.agent().updates(), 0);  // no env steps yet: waits for data
    publish_stats(rn, "replay", {{"online_tuples", 3}, {"evicted_tuples", 2}});
    spin(s, 50);
    EXPECT_EQ(s.env_steps(), 5);
    EXPECT_EQ(s.agent().updates(), 5);  // UTD 1: exactly one update per env step
    replay.poison_next = true;
    publish_stats(rn, "replay", {{"online_tuples", 8}, {"evicted_tuples", 2}});
    spin(s, 80);
    EXPECT_EQ(s.bad_batches(), 1u);  // the NaN batch was dropped, not trained on
    EXPECT_EQ(s.agent().updates(), 10);
    EXPECT_EQ(s.demo_short_batches(), 0u);
    an.spin_once(0);
    auto latest = receiver.take();
    ASSERT_TRUE(latest.has_value());
    EXPECT_EQ(latest->first, 5);  // v0 on start + one version per 2 updates
    Policy p = Policy::from_bytes(latest->second);
    Batch one = testing::random_batch(c.spec, 1, 1);
    std::mt19937 rng(1);
    float a[3];
    p.act(one.obs.data(), one.proprio.data(), true, rng, a);
    for (float v : a) EXPECT_LE(std::abs(v), 1.f);
    s.checkpoint();  // as on SIGTERM
  }
  {
    Db db(path);
    replay.short_demos = true;
    MemoryTransport tl2(bus);  // a restarted process: new transport, new subscriptions
    Node ln2(tl2, "learner");
    LearnerService s(ln2, db, c, o, std::nullopt);
    EXPECT_TRUE(s.resumed());
    EXPECT_EQ(s.agent().updates(), 10);
    EXPECT_EQ(s.env_steps(), 10);
    spin(s, 30);
    EXPECT_EQ(s.agent().updates(), 10);  // budget used up: nothing to replay after a restart
    publish_stats(rn, "replay", {{"online_tuples", 9}, {"evicted_tuples", 2}});
    spin(s, 30);
    EXPECT_EQ(s.agent().updates(), 11);
    EXPECT_GE(s.demo_short_batches(), 1u);  // 1 demo < floor(16 * 0.25)
    Db check(path);
    RunDb rdb(check);
    EXPECT_EQ(rdb.checkpoint_count(), 1);
  }
}

}  // namespace
}  // namespace lane::learner
