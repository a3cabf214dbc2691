// Batches through the client's shared-memory slots (core/bus/shm_slots.h): the same bytes as over the
// bus, the fall-back to the bus when the replay cannot map the segment (another host, a refused
// object, a restarted replay), hostile requests naming segments, and notices whose slot does not
// hold the batch.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cstdlib>
#include <cstring>

#include "core/bus/batch_client.h"
#include "core/bus/batch_codec.h"
#include "core/bus/channels.h"
#include "core/clock.h"
#include "core/bus/transport.h"
#include "lane/batch_chunk_t.hpp"
#include "replay/service.h"
#include "tests/replay/test_util.h"

namespace lane {
namespace {

using replay::testing::fresh_db;
using replay::testing::rec;
using replay::testing::small_options;

bool name_exists(const std::string& name) {
  struct stat st {};
  return stat(("/dev/shm" + name).c_str(), &st) == 0;
}

// A replay with 6 episodes of 5 steps (the first a demo) and a client on its own memory bus.
struct Rig {
  explicit Rig(bool shm, int64_t seed = 5) : bus(std::make_shared<MemoryBus>()), rt(bus), lt(bus) {
    replay::ReplayOptions ro = small_options(fresh_db());
    ro.commit_ms = 0;
    ro.chunk_size = 1024;
    ro.seed = seed;
    store = std::make_unique<replay::ReplayStore>(ro);
    for (int e = 0; e < 6; ++e)
      for (int k = 0; k < 5; ++k) store->submit(rec(0, e, k, 5, e == 0));
    store->commit();
    service = std::make_unique<replay::ReplayService>(rnode, *store);
    BatchClientOptions bo;
    bo.client = "learner";
    bo.batch_size = 16;
    bo.demo_fraction = 0.25f;
    bo.prefetch = 2;
    bo.shared_memory = shm;
    bo.request_timeout_s = 0.02;  // requests a restarted replay lost are re-sent soon
    client = std::make_unique<BatchClient>(lnode, bo, 1);
  }
  // Runs the bus until n batches were taken (at most 10 s), calling after_poll() after each of the
  // client's polls (its requests sent, the replay not yet run); what was taken, in order.
  std::vector<Batch> take(size_t n, const std::function<void()>& after_poll = {}) {
    std::vector<Batch> got;
    const double end = mono_s() + 10;
    while (got.size() < n && mono_s() < end) {
      client->poll();
      if (after_poll) after_poll();
      service->step(0);
      lnode.spin_once(1);
      if (auto b = client->try_take()) got.push_back(std::move(*b));
    }
    return got;
  }
  std::shared_ptr<MemoryBus> bus;
  MemoryTransport rt, lt;
  Node rnode{rt, "replay"}, lnode{lt, "learner"};
  std::unique_ptr<replay::ReplayStore> store;
  std::unique_ptr<replay::ReplayService> service;
  std::unique_ptr<BatchClient> client;
};

TEST(ReplayShm, BatchesAfterTheFirstGoThroughTheSlotsWithTheBusesBytes) {
  Rig bus(false), shm(true);
  std::vector<Batch> a = bus.take(6), b = shm.take(6);
  ASSERT_EQ(a.size(), 6u);
  ASSERT_EQ(b.size(), 6u);
  for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(encode_batch(a[i]), encode_batch(b[i])) << "batch " << i;
  // The first batch sized the slots; every one requested after it came through them.
  EXPECT_EQ(bus.client->stats().shm_batches, 0u);
  EXPECT_GE(shm.client->stats().shm_batches, 4u);
  EXPECT_EQ(shm.client->stats().shm_fallbacks, 0u);
  EXPECT_EQ(shm.service->counters().batches_shm, shm.client->stats().shm_batches);
  EXPECT_EQ(shm.client->stats().bad_payloads, 0u);
  ASSERT_NE(shm.client->shared_memory(), nullptr);
  EXPECT_EQ(shm.client->shared_memory()->slots(), 2);  // prefetch
  // The replay mapped it, so the name is gone: nothing left in /dev/shm if the client is killed.
  EXPECT_FALSE(name_exists(shm.client->shared_memory()->name()));
  EXPECT_LT(shm.service->counters().chunks_sent, bus.service->counters().chunks_sent);
}

// /dev/shm full (run by tests/replay/shm_full.sh in a mount namespace with a tiny full tmpfs on
// /dev/shm; skipped elsewhere): the client cannot make its segment, so every batch comes over
// the bus, the same bytes, and nothing dies of SIGBUS.
TEST(ReplayShm, AFullDevShmMeansTheBusNotASigbus) {
  if (!std::getenv("LANE_TINY_SHM")) GTEST_SKIP() << "run by tests/replay/shm_full.sh";
  Rig bus(false), shm(true);
  std::vector<Batch> a = bus.take(6), b = shm.take(6);
  ASSERT_EQ(b.size(), 6u);
  for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(encode_batch(a[i]), encode_batch(b[i])) << "batch " << i;
  EXPECT_EQ(shm.client->stats().shm_batches, 0u);
  EXPECT_EQ(shm.client->shared_memory(), nullptr);
  EXPECT_EQ(shm.service->counters().batches_shm, 0u);
}

// As a replay on another host would: it cannot open the name; every batch comes over the bus,
// the client drops its segment (removing the name) and does not make another before shm_retry_s.
TEST(ReplayShm, AReplayThatCannotMapTheSegmentAnswersOverTheBus) {
  Rig r(true);
  std::string name;
  std::vector<Batch> got = r.take(6, [&] {
    if (name.empty() && r.client->shared_memory()) {  // made readable by others before the replay maps it
      name = r.client->shared_memory()->name();
      ASSERT_EQ(chmod(("/dev/shm" + name).c_str(), 0644), 0);
    }
  });
  ASSERT_FALSE(name.empty());
  ASSERT_EQ(got.size(), 6u);
  EXPECT_EQ(r.client->stats().shm_batches, 0u);
  EXPECT_EQ(r.client->stats().shm_fallbacks, 1u);
  EXPECT_EQ(r.client->shared_memory(), nullptr);
  EXPECT_FALSE(name_exists(name));
  EXPECT_EQ(r.service->counters().shm_refused, 1u);  // the second request naming it: remembered
  EXPECT_EQ(r.service->counters().batches_shm, 0u);
}

// A restarted replay (a new process) cannot map the removed name: the client's next batch comes
// over the bus, and it makes a new segment at once, which the new replay maps.
TEST(ReplayShm, ARestartedReplayGetsANewSegment) {
  Rig r(true);
  ASSERT_EQ(r.take(4).size(), 4u);
  ASSERT_NE(r.client->shared_memory(), nullptr);
  const std::string first = r.client->shared_memory()->name();
  const uint64_t before = r.client->stats().shm_batches;
  EXPECT_GE(before, 2u);
  r.service.reset();
  r.service = std::make_unique<replay::ReplayService>(r.rnode, *r.store);
  ASSERT_EQ(r.take(6).size(), 6u);
  EXPECT_GE(r.client->stats().shm_fallbacks, 1u);
  ASSERT_NE(r.client->shared_memory(), nullptr);
  EXPECT_NE(r.client->shared_memory()->name(), first);
  EXPECT_GE(r.service->counters().batches_shm, 3u);
  EXPECT_EQ(r.client->stats().bad_payloads, 0u);
}

// Requests on the bus naming segments: names the replay refuses, a slot outside a real segment.
// Each is answered over the bus, nothing is written into the segment, and the service goes on.
TEST(ReplayShm, HostileSegmentNamesAndSlotsAreAnsweredOverTheBus) {
  Rig r(false);
  ShmSlots victim = ShmSlots::create(1, 4096);
  int bus_replies = 0, notices = 0;
  r.lnode.subscribe<batch_chunk_t>(
      channel::kBatch,
      [&](const batch_chunk_t& c) {
        if (c.client != "hostile") return;
        if (c.in_shm) ++notices;
        else bus_replies += c.index == 0;
      },
      channel::kStreamQueue);
  struct Named {
    std::string name;
    int32_t slot;
  };
  const std::vector<Named> asks = {{"../../etc/passwd", 0},
                                   {"/lane-batch-0123456789abcdef0123456789abcdef", 0},
                                   {victim.name(), 1},
                                   {victim.name(), -1},
                                   {victim.name(), 1 << 30}};
  int64_t id = 9000;
  for (const Named& n : asks) {
    batch_request_t q{};
    q.client = "hostile";
    q.request_id = id++;
    q.size = 4;
    q.demo_fraction = -1;
    q.seq_len = 1;
    q.shm_name = n.name;
    q.shm_slot = n.slot;
    r.lnode.publish(channel::kBatchRequest, q);
  }
  for (int k = 0; k < 50; ++k) {
    r.service->step(0);
    r.lnode.spin_once(0);
  }
  EXPECT_EQ(bus_replies, int(asks.size()));
  EXPECT_EQ(notices, 0);
  EXPECT_FALSE(victim.holds(0, 9002));
  EXPECT_EQ(r.service->counters().shm_refused, 2u);
  EXPECT_EQ(r.service->counters().bad_requests, 0u);
}

// A notice whose slot does not hold the batch (a forged one, or a write the client raced): not
// taken, counted, and the request re-sent until the slot does hold it.
TEST(ReplayShm, ANoticeWithoutTheBatchInItsSlotIsNotTaken) {
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport st(bus), ct(bus);
  Node server(st, "replay"), node(ct, "learner");
  int asked = 0;
  server.subscribe<batch_request_t>(
      channel::kBatchRequest,
      [&](const batch_request_t& q) {
        ++asked;
        Batch b;
        b.request_id = q.request_id;
        b.n_cameras = 1, b.height = 2, b.width = 2, b.action_dim = 1;
        b.resize(2);
        std::vector<uint8_t> bytes = encode_batch(b);
        batch_chunk_t c{};
        c.client = q.client;
        c.request_id = q.request_id;
        c.count = 1;
        c.total_size = int64_t(bytes.size());
        if (q.shm_name.empty()) {
          c.data = bytes;
          c.size = int32_t(bytes.size());
        } else {
          c.in_shm = 1;  // the first time: a notice with nothing written
          if (asked > 2) {
            std::optional<ShmSlots> seg = ShmSlots::open(q.shm_name, nullptr);
            EXPECT_TRUE(seg && seg->write(q.shm_slot, q.request_id, bytes.size(),
                                          [&](uint8_t* d) { std::memcpy(d, bytes.data(), bytes.size()); }));
          }
        }
        server.publish(channel::kBatch, c);
      },
      64);
  BatchClientOptions o;
  o.client = "learner";
  o.batch_size = 2;
  o.prefetch = 1;
  o.request_timeout_s = 0;  // re-send at every poll
  o.shared_memory = true;
  BatchClient client(node, o, 1);
  std::vector<Batch> got;
  for (int it = 0; it < 20 && got.size() < 2; ++it) {
    client.poll();
    server.spin_once(0);
    node.spin_once(0);
    if (auto b = client.try_take()) got.push_back(std::move(*b));
  }
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(client.stats().shm_torn, 1u);
  EXPECT_EQ(client.stats().shm_batches, 1u);
  EXPECT_EQ(client.stats().bad_payloads, 0u);
}

}  // namespace
}  // namespace lane
