// The core pieces other services link: batch codec, Outbox, BatchClient, and the service over
// the in-memory bus with loss (dropped records and chunks, duplicates, undecodable bytes).
#include <gtest/gtest.h>

#include <climits>

#include "core/bus/batch_client.h"
#include "core/bus/batch_codec.h"
#include "core/bus/channels.h"
#include "core/bus/outbox.h"
#include "core/bus/transport.h"
#include "lane/ack_t.hpp"
#include "lane/batch_chunk_t.hpp"
#include "replay/service.h"
#include "tests/replay/test_util.h"

namespace lane {
namespace {

using replay::testing::fresh_db;
using replay::testing::rec;
using replay::testing::small_options;

Batch sample_batch() {
  Batch b;
  b.request_id = 42;
  b.mode = 1;
  b.demo_fraction = 0.25f;
  b.bonus_version = 3;
  b.scan_end = true;
  b.store_tuples = 99;
  b.n_cameras = 2;
  b.height = 2;
  b.width = 3;
  b.action_dim = 2;
  b.proprio_dim = 1;
  b.resize(2);
  for (size_t i = 0; i < b.obs.size(); ++i) {
    b.obs[i] = uint8_t(i);
    b.next_obs[i] = uint8_t(255 - i);
  }
  b.ids = {7, 9};
  b.actions = {0.5f, -0.5f, 1.f, -1.f};
  b.reward = {-1, 100};
  b.bonus = {0.5f, 0};
  b.reward_dense = {-0.5f, 100};
  b.terminal = {0, 1};
  b.is_demo = {1, 0};
  b.weights = {1.f, 0.25f};
  b.proprio = {1, 2};
  b.next_proprio = {3, 4};
  return b;
}

TEST(BatchCodec, RoundTripAndRejects) {
  Batch b = sample_batch();
  std::vector<uint8_t> bytes = encode_batch(b);
  Batch d = decode_batch(bytes);
  EXPECT_EQ(d.request_id, 42);
  EXPECT_EQ(d.mode, 1);
  EXPECT_FLOAT_EQ(d.demo_fraction, 0.25f);
  EXPECT_EQ(d.bonus_version, 3);
  EXPECT_TRUE(d.scan_end);
  EXPECT_EQ(d.store_tuples, 99);
  EXPECT_EQ(d.image_bytes(), 36u);  // 2 cameras x 2 x 3 x 3
  EXPECT_EQ(d.ids, b.ids);
  EXPECT_EQ(d.obs, b.obs);
  EXPECT_EQ(d.next_obs, b.next_obs);
  EXPECT_EQ(d.actions, b.actions);
  EXPECT_EQ(d.reward_dense, b.reward_dense);
  EXPECT_EQ(d.terminal, b.terminal);
  EXPECT_EQ(d.is_demo, b.is_demo);
  EXPECT_EQ(d.weights, b.weights);
  EXPECT_EQ(d.next_proprio, b.next_proprio);
  EXPECT_EQ(d.demo_count(), 1);
  std::vector<uint8_t> cut(bytes.begin(), bytes.end() - 1);
  EXPECT_THROW(decode_batch(cut), BatchFormatError);
  std::vector<uint8_t> bad = bytes;
  bad[0] ^= 1;
  EXPECT_THROW(decode_batch(bad), BatchFormatError);
  bytes.push_back(0);
  EXPECT_THROW(decode_batch(bytes), BatchFormatError);
}

// 2 windows of 3 tuples: episode (1, 5) steps 4..6 (demo), episode (2, 8) steps 1..3 (a goal last).
Batch window_batch() {
  Batch b;
  b.request_id = 43;
  b.mode = 1;
  b.n_cameras = 1;
  b.height = 1;
  b.width = 2;
  b.action_dim = 1;
  b.proprio_dim = 0;
  b.seq_len = 3;
  b.resize(6);
  b.ids = {10, 11, 12, 20, 21, 22};
  b.actor_id = {1, 1, 1, 2, 2, 2};
  b.episode_id = {5, 5, 5, 8, 8, 8};
  b.step = {4, 5, 6, 1, 2, 3};
  b.is_demo = {1, 1, 1, 0, 0, 0};
  b.terminal = {0, 0, 0, 0, 0, 1};
  b.weights = {1, 1, 1, 0.5f, 0.5f, 0.5f};
  for (size_t i = 0; i < b.obs.size(); ++i) b.obs[i] = uint8_t(3 * i);
  return b;
}

TEST(BatchCodec, WindowsRoundTripAndInconsistentOnesAreRejected) {
  Batch b = window_batch();
  Batch d = decode_batch(encode_batch(b));
  EXPECT_EQ(d.seq_len, 3);
  EXPECT_EQ(d.size(), 6u);
  EXPECT_EQ(d.windows(), 2u);
  EXPECT_EQ(d.demo_count(), 1);  // demo windows, not demo tuples
  EXPECT_EQ(d.step, b.step);
  EXPECT_EQ(d.obs, b.obs);
  EXPECT_EQ(d.weights, b.weights);
  EXPECT_EQ(d.terminal, b.terminal);
  EXPECT_EQ(sample_batch().demo_count(), 1);  // single tuples: demo tuples
  auto rejected = [](Batch x, const std::string& why) {
    try {
      decode_batch(encode_batch(x));
      ADD_FAILURE() << "accepted: " << why;
    } catch (const BatchFormatError& e) {
      SUCCEED() << e.what();
    }
  };
  Batch x = window_batch();
  x.seq_len = 4;  // 6 tuples are not windows of 4
  rejected(x, "size % seq_len");
  x.seq_len = 0;
  rejected(x, "seq_len 0");
  x.seq_len = -3;
  rejected(x, "negative seq_len");
  x = window_batch();
  x.step[4] = 3;  // 1, 3, 3
  rejected(x, "steps not consecutive");
  x = window_batch();
  x.episode_id[2] = 6;
  rejected(x, "two episodes");
  x = window_batch();
  x.actor_id[3] = 1;
  rejected(x, "two actors");
  x = window_batch();
  x.truncated[1] = 1;  // episode ended on the middle element
  rejected(x, "end inside");
  x = window_batch();
  x.is_demo[5] = 1;
  rejected(x, "demo and online mixed");
  x = window_batch();
  x.mode = 2;  // MODE_SCAN
  rejected(x, "window in scan mode");
  x = window_batch();
  x.seq_len = 1;  // the same tuples as single ones: fine
  EXPECT_EQ(decode_batch(encode_batch(x)).windows(), 6u);
  // A payload of format version 1 (no seq_len) is refused, not misread.
  std::vector<uint8_t> v1 = encode_batch(sample_batch());
  v1[4] = 1;
  try {
    decode_batch(v1);
    ADD_FAILURE() << "version 1 accepted";
  } catch (const BatchFormatError& e) {
    EXPECT_NE(std::string(e.what()).find("version 1"), std::string::npos) << e.what();
  }
}

TEST(Outbox, NumbersWindowsResendsAndForgets) {
  OutboxOptions o;
  o.actor_id = 3;
  o.actor_epoch = 77;
  o.capacity = 5;
  o.resend_timeout_s = 1.0;
  o.max_in_flight = 2;
  Outbox box(o);
  for (int k = 0; k < 5; ++k) EXPECT_EQ(box.add(rec(0, 0, k)), k);
  EXPECT_TRUE(box.full());
  EXPECT_EQ(box.add(rec(0, 0, 5)), -1);
  auto d = box.due(10.0);
  ASSERT_EQ(d.size(), 2u);  // window of 2
  EXPECT_EQ(d[0]->record_seq, 0);
  EXPECT_EQ(d[0]->actor_id, 3);
  EXPECT_EQ(d[0]->actor_epoch, 77);
  EXPECT_TRUE(box.due(10.5).empty());  // not yet due again, window full
  ack_t a{};
  a.n = 2;
  a.actor_id = {3, 3};
  a.actor_epoch = {76, 77};  // another epoch's ack is ignored
  a.acked_seq = {4, 0};
  box.on_ack(a);
  EXPECT_EQ(box.acked_seq(), 0);
  EXPECT_EQ(box.pending(), 4u);
  d = box.due(10.6);
  ASSERT_EQ(d.size(), 1u);  // seq 2 (seq 1 still in flight, not due)
  EXPECT_EQ(d[0]->record_seq, 2);
  d = box.due(11.0);
  ASSERT_EQ(d.size(), 1u);  // seq 1 resent after 1 s; window still full
  EXPECT_EQ(d[0]->record_seq, 1);
  EXPECT_EQ(box.resends(), 1u);
  a.n = 1;
  a.actor_id = {3};
  a.actor_epoch = {77};
  a.acked_seq = {5};  // seq 5 was never published: a forged ack, ignored and counted
  box.on_ack(a);
  EXPECT_EQ(box.pending(), 4u);
  EXPECT_EQ(box.bad_acks(), 1u);
  a.acked_seq = {4};
  box.on_ack(a);
  EXPECT_TRUE(box.empty());
  EXPECT_EQ(box.add(rec(0, 0, 5)), 5);
}

// A replay service and a lossy actor on one in-memory bus. Every 4th LANE_TRANSITION publish
// and every 5th LANE_BATCH chunk are dropped; the actor also duplicates; garbage is sent too.
TEST(ReplayService, LossyBusStillDeliversEverythingOnce) {
  auto bus = std::make_shared<MemoryBus>();
  int n_tr = 0, n_chunk = 0;
  bus->drop = [&](const std::string& ch) {
    if (ch == channel::kTransition) return ++n_tr % 4 == 0;
    if (ch == channel::kBatch) return ++n_chunk % 5 == 0;
    return false;
  };
  MemoryTransport replay_t(bus), actor_t(bus), learner_t(bus);
  Node replay_node(replay_t, "replay"), actor_node(actor_t, "actor"), learner_node(learner_t, "learner");
  replay::ReplayOptions ro = small_options(fresh_db());
  ro.commit_ms = 0;
  ro.chunk_size = 1024;  // a 16-tuple batch of 96-byte images is several chunks
  replay::ReplayStore store(ro);
  replay::ReplayService service(replay_node, store);

  OutboxOptions oo;
  oo.actor_id = 1;
  oo.actor_epoch = 1000;
  oo.resend_timeout_s = 1.0;
  oo.max_in_flight = 16;
  Outbox box(oo);
  actor_node.subscribe<ack_t>(channel::kAck, [&](const ack_t& a) { box.on_ack(a); }, channel::kSmallQueue);
  const int episodes = 6, steps = 5;
  for (int e = 0; e < episodes; ++e)
    for (int k = 0; k < steps; ++k) box.add(rec(0, e, k, steps, e == 0));
  const uint8_t garbage[5] = {1, 2, 3, 4, 5};
  actor_t.publish(channel::kTransition, garbage, sizeof garbage);
  double fake_now = 0;
  for (int it = 0; it < 200 && !box.empty(); ++it) {
    fake_now += 1.5;  // every un-acked record is due again each iteration
    int k = 0;
    for (const transition_t* r : box.due(fake_now)) {
      transition_t c = *r;
      actor_node.publish(channel::kTransition, c);
      if (++k % 3 == 0) actor_node.publish(channel::kTransition, c);  // duplicate
    }
    service.step(0);
    service.step(0);
    actor_node.spin_once(0);
  }
  ASSERT_TRUE(box.empty());
  EXPECT_EQ(store.records().count(), episodes * steps);
  EXPECT_EQ(store.index().tuples(), size_t(episodes * (steps - 1)));
  EXPECT_GT(store.counters().duplicates, 0u);
  EXPECT_GT(box.resends(), 0u);
  EXPECT_EQ(replay_node.rejected(channel::kTransition), 1u);

  BatchClientOptions bo;
  bo.client = "learner";
  bo.batch_size = 16;
  bo.demo_fraction = 0.25f;
  bo.prefetch = 2;
  bo.chunk_timeout_s = 0;    // re-request missing chunks at every poll
  bo.request_timeout_s = 0;
  bo.max_retries = 1 << 20;
  BatchClient client(learner_node, bo, 1);
  std::vector<Batch> got;
  for (int it = 0; it < 200 && got.size() < 3; ++it) {
    client.poll();
    service.step(0);
    learner_node.spin_once(0);
    if (auto b = client.try_take()) got.push_back(std::move(*b));
  }
  ASSERT_EQ(got.size(), 3u) << "requests " << client.stats().requests << " chunks " << client.stats().chunks
                            << " bad " << client.stats().bad_payloads << " served " << service.counters().batches_served
                            << " bad req " << service.counters().bad_requests << " abandoned " << client.stats().abandoned;
  EXPECT_GT(client.stats().rerequests + client.stats().request_resends, 0u);
  for (const Batch& b : got) {
    ASSERT_EQ(b.size(), 16u);
    EXPECT_GE(b.demo_count(), 4);
    const size_t ib = b.image_bytes();
    for (size_t i = 0; i < b.size(); ++i) {
      EXPECT_TRUE(replay::check_synthetic_images(&b.obs[i * ib], ib, 0, b.episode_id[i], b.step[i] - 1));
      EXPECT_TRUE(replay::check_synthetic_images(&b.next_obs[i * ib], ib, 0, b.episode_id[i], b.step[i]));
    }
  }
  // Windows of 4 over the same lossy bus: a second client with seq_len 4 (16 windows, 64 tuples).
  BatchClientOptions wo = bo;
  wo.client = "tdmpc";
  wo.seq_len = 4;
  wo.mode = batch_request_t::MODE_PRIORITIZED;
  BatchClient wclient(learner_node, wo, 1000);
  std::vector<Batch> wins;
  for (int it = 0; it < 400 && wins.size() < 2; ++it) {
    wclient.poll();
    client.poll();
    service.step(0);
    learner_node.spin_once(0);
    if (auto b = wclient.try_take()) wins.push_back(std::move(*b));
    client.try_take();
  }
  ASSERT_EQ(wins.size(), 2u) << "bad " << wclient.stats().bad_payloads << " bad req "
                             << service.counters().bad_requests;
  for (const Batch& b : wins) {
    EXPECT_EQ(b.seq_len, 4);
    ASSERT_EQ(b.size(), 64u);
    EXPECT_GE(b.demo_count(), 4);  // ceil(16 * 0.25) demo windows
    const size_t ib = b.image_bytes();
    for (size_t i = 0; i < b.size(); ++i) {
      if (i % 4) {
        EXPECT_EQ(b.step[i], b.step[i - 1] + 1);
        EXPECT_EQ(b.episode_id[i], b.episode_id[i - 1]);
      }
      EXPECT_TRUE(replay::check_synthetic_images(&b.obs[i * ib], ib, 0, b.episode_id[i], b.step[i] - 1));
      EXPECT_TRUE(replay::check_synthetic_images(&b.next_obs[i * ib], ib, 0, b.episode_id[i], b.step[i]));
    }
  }
  EXPECT_EQ(wclient.stats().bad_payloads, 0u);
  EXPECT_EQ(service.counters().bad_requests, 0u);

  // Hostile requests straight on the bus: refused and counted, nothing sent, the service goes on.
  int hostile = 0, hostile_chunks = 0;
  learner_node.subscribe<batch_chunk_t>(
      channel::kBatch, [&](const batch_chunk_t& c) { hostile_chunks += c.client == "hostile"; }, channel::kStreamQueue);
  for (int32_t L : {-1, INT32_MIN, 65, INT32_MAX}) {
    batch_request_t q{};
    q.client = "hostile";
    q.request_id = 7000 + hostile++;
    q.size = 4;
    q.seq_len = L;
    learner_node.publish(channel::kBatchRequest, q);
  }
  for (int8_t m : {batch_request_t::MODE_SCAN, batch_request_t::MODE_SCAN_STALE}) {
    batch_request_t q{};
    q.client = "hostile";
    q.request_id = 7000 + hostile++;
    q.size = 4;
    q.mode = m;
    q.seq_len = 2;
    learner_node.publish(channel::kBatchRequest, q);
  }
  batch_request_t big{};
  big.client = "hostile";
  big.request_id = 7000 + hostile++;
  big.size = 4096;  // max_batch tuples, but as windows of 2
  big.seq_len = 2;
  learner_node.publish(channel::kBatchRequest, big);
  // One request served per step, behind the clients' re-requests still queued.
  for (int k = 0; k < 20000 && service.counters().bad_requests < uint64_t(hostile); ++k) {
    service.step(0);
    learner_node.spin_once(0);
  }
  EXPECT_EQ(service.counters().bad_requests, uint64_t(hostile));
  EXPECT_EQ(hostile_chunks, 0);

  // Scan pages through every tuple in id order (pages of 7, chunks still dropped).
  std::vector<int64_t> ids;
  int64_t after = 0;
  bool end = false;
  for (int page = 0; page < 20 && !end; ++page) {
    int64_t id = client.request_scan(after, 7);
    std::optional<Batch> b;
    for (int it = 0; it < 200 && !b; ++it) {
      while (replay_t.pending() > 0) service.step(0);  // every re-request is answered
      learner_node.spin_once(0);
      client.poll();
      b = client.take_scan(id);
    }
    ASSERT_TRUE(b.has_value());
    EXPECT_LE(b->size(), 7u);
    for (int64_t x : b->ids) ids.push_back(x);
    if (!b->ids.empty()) after = b->ids.back();
    end = b->scan_end;
  }
  EXPECT_TRUE(end);
  EXPECT_EQ(ids.size(), size_t(episodes * (steps - 1)));
  EXPECT_TRUE(std::is_sorted(ids.begin(), ids.end()));
}

// A batch whose seq_len is not the requested one is a bad payload: a fake replay answers every
// request with single tuples; a client asking for windows of 3 takes none of them.
TEST(BatchClient, RefusesABatchOfAnotherSeqLen) {
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport server_t(bus), client_t(bus);
  Node server(server_t, "replay"), node(client_t, "learner");
  std::vector<int32_t> asked;
  server.subscribe<batch_request_t>(
      channel::kBatchRequest,
      [&](const batch_request_t& q) {
        asked.push_back(q.seq_len);
        Batch b = sample_batch();  // 2 single tuples
        b.request_id = q.request_id;
        b.mode = q.mode;
        std::vector<uint8_t> bytes = encode_batch(b);
        batch_chunk_t c{};
        c.client = q.client;
        c.request_id = q.request_id;
        c.index = 0;
        c.count = 1;
        c.total_size = int64_t(bytes.size());
        c.data = bytes;
        c.size = int32_t(bytes.size());
        server.publish(channel::kBatch, c);
      },
      64);
  BatchClientOptions o;
  o.client = "learner";
  o.batch_size = 2;
  o.seq_len = 3;
  o.prefetch = 1;
  o.request_timeout_s = 1e9;
  BatchClient client(node, o, 1);
  for (int it = 0; it < 5; ++it) {
    client.poll();
    server.spin_once(0);
    node.spin_once(0);
  }
  ASSERT_FALSE(asked.empty());
  EXPECT_EQ(asked[0], 3);  // the request carries seq_len
  EXPECT_FALSE(client.try_take().has_value());
  EXPECT_EQ(client.stats().bad_payloads, 1u);
  EXPECT_EQ(client.stats().completed, 0u);
  // Single tuples asked for (seq_len 1, the default) and scans (sent as 0) are taken.
  client.set_seq_len(1);
  BatchClientOptions o1 = o;
  o1.client = "embedder";
  o1.seq_len = 1;
  BatchClient single(node, o1, 100);
  for (int it = 0; it < 5 && single.ready() == 0; ++it) {
    single.poll();
    server.spin_once(0);
    node.spin_once(0);
  }
  EXPECT_EQ(asked.back(), 1);
  auto b = single.try_take();
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->seq_len, 1);
  const int64_t sid = single.request_scan(0, 10);
  for (int it = 0; it < 5; ++it) {
    server.spin_once(0);
    node.spin_once(0);
  }
  EXPECT_EQ(asked.back(), 0);
  EXPECT_TRUE(single.take_scan(sid).has_value());
}

}  // namespace
}  // namespace lane
