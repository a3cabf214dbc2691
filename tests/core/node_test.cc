// Typed node over the in-memory transport: header filled, decode errors counted, handler
// exceptions surface from spin_once (not through the transport callback), queue bound honoured,
// unsubscribe. The LcmBus cases use real LCM and run inside scripts/netns (ctest
// core_lcm_bulk_bus); outside a namespace they skip.
#include <gtest/gtest.h>

#include <lcm/lcm-cpp.hpp>

#include <cstdlib>

#include "core/channels.h"
#include "core/node.h"
#include "lane/heartbeat_t.hpp"
#include "lane/stats_t.hpp"

namespace lane {
namespace {

TEST(Node, PublishFillsHeaderAndDelivers) {
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport ta(bus), tb(bus);
  Node a(ta, "a"), b(tb, "b");
  std::vector<heartbeat_t> got;
  b.subscribe<heartbeat_t>("HB", [&](const heartbeat_t& m) { got.push_back(m); }, 10);
  heartbeat_t m;
  m.role = "test";
  a.publish("HB", m);
  a.publish("HB", m);
  a.publish("OTHER", m);
  EXPECT_EQ(b.spin_once(0), 2);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].header.sender, "a");
  EXPECT_EQ(got[0].header.seq, 0);
  EXPECT_EQ(got[1].header.seq, 1);
  EXPECT_GT(got[1].header.utime, 0);
  EXPECT_EQ(got[0].role, "test");
  EXPECT_EQ(b.spin_once(0), 0);
}

TEST(Node, UndecodableBytesAreCountedNotDelivered) {
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport ta(bus), tb(bus);
  Node b(tb, "b");
  int n = 0;
  b.subscribe<stats_t>("S", [&](const stats_t&) { ++n; }, 10);
  const uint8_t junk[5] = {1, 2, 3, 4, 5};
  ta.publish("S", junk, sizeof junk);
  heartbeat_t wrong_type;
  Node a(ta, "a");
  a.publish("S", wrong_type);  // fingerprint mismatch
  b.spin_once(0);
  EXPECT_EQ(n, 0);
  EXPECT_EQ(b.decode_errors("S"), 2u);
  EXPECT_EQ(b.decode_errors(), 2u);
}

TEST(Node, HandlerExceptionSurfacesFromSpin) {
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport t(bus);
  Node n(t, "n");
  n.subscribe<heartbeat_t>("HB", [](const heartbeat_t&) { throw std::runtime_error("boom"); }, 10);
  heartbeat_t m;
  n.publish("HB", m);
  EXPECT_THROW(n.spin_once(0), std::runtime_error);
  n.publish("HB", m);
  EXPECT_THROW(n.spin_once(0), std::runtime_error);  // the node keeps working afterwards
}

TEST(Node, QueueCapacityDropsTheExcess) {
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport t(bus);
  Node n(t, "n");
  int got = 0;
  n.subscribe<heartbeat_t>("HB", [&](const heartbeat_t&) { ++got; }, 3);
  heartbeat_t m;
  for (int i = 0; i < 10; ++i) n.publish("HB", m);
  n.spin_once(0);
  EXPECT_EQ(got, 3);
}

TEST(Node, BusDropHookLosesMessages) {
  auto bus = std::make_shared<MemoryBus>();
  int k = 0;
  bus->drop = [&](const std::string&) { return (k++ % 2) == 0; };
  MemoryTransport t(bus);
  Node n(t, "n");
  int got = 0;
  n.subscribe<heartbeat_t>("HB", [&](const heartbeat_t&) { ++got; }, 100);
  heartbeat_t m;
  for (int i = 0; i < 10; ++i) n.publish("HB", m);
  n.spin_once(0);
  EXPECT_EQ(got, 5);
}


TEST(Node, UnsubscribedHandlerIsNeverCalledAgain) {
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport ta(bus), tb(bus);
  Node a(ta, "a"), b(tb, "b");
  int got = 0, kept = 0;
  const int id = b.subscribe<heartbeat_t>("HB", [&](const heartbeat_t&) { ++got; }, 10);
  b.subscribe<heartbeat_t>("HB", [&](const heartbeat_t&) { ++kept; }, 10);
  heartbeat_t m;
  a.publish("HB", m);  // queued for both, then one unsubscribes before it is handled
  b.unsubscribe(id);
  a.publish("HB", m);
  b.spin_once(0);
  EXPECT_EQ(got, 0);
  EXPECT_EQ(kept, 2);
  b.unsubscribe(id);    // twice: ignored
  b.unsubscribe(999);   // unknown: ignored
}

TEST(Transport, BulkUrlIsTheNextUdpmPort) {
  EXPECT_EQ(bulk_lcm_url("udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"),
            "udpm://239.255.76.67:7668?ttl=0&recv_buf_size=4194304");
  EXPECT_EQ(bulk_lcm_url("udpm://239.1.2.3:9000"), "udpm://239.1.2.3:9001");
  EXPECT_EQ(bulk_lcm_url("udpm://239.1.2.3"), "udpm://239.1.2.3:7668");  // LCM's default port
  EXPECT_EQ(bulk_lcm_url("udpm://"), "udpm://239.255.76.67:7668");
  EXPECT_EQ(bulk_lcm_url("tcpq://localhost:7700"), "");  // one bus for everything
  EXPECT_EQ(bulk_lcm_url("memq://"), "");
  EXPECT_THROW(bulk_lcm_url("udpm://239.1.2.3:http"), TransportError);
  EXPECT_TRUE(channel::is_bulk(channel::kBatch));
  EXPECT_FALSE(channel::is_bulk(channel::kTransition));
}

// Spins every node until pred() or 2 s.
template <class P, class S>
bool spin_until(std::initializer_list<Node*> nodes, S also, P pred) {
  const double end = mono_s() + 2.0;
  while (!pred() && mono_s() < end) {
    for (Node* n : nodes) n->spin_once(5);
    also();
  }
  return pred();
}

TEST(LcmBus, BulkChannelsReachOnlyTheirSubscribers) {
  if (!std::getenv("LANE_IN_NETNS")) GTEST_SKIP() << "real LCM: run inside scripts/netns";
  const std::string url = "udpm://239.255.76.67:7667?ttl=0";
  auto tp = make_lcm_transport(url), tb = make_lcm_transport(url), tm = make_lcm_transport(url);
  Node pub(*tp, "pub"), batches(*tb, "batches"), monitor(*tm, "monitor");
  int b_batch = 0, b_stats = 0, m_any = 0, m_batch = 0;
  const int sub = batches.subscribe<heartbeat_t>(channel::kBatch, [&](const heartbeat_t&) { ++b_batch; }, 100);
  batches.subscribe<heartbeat_t>(channel::kStats, [&](const heartbeat_t&) { ++b_stats; }, 100);
  // A monitor listening to every channel of the main bus never sees bulk traffic.
  tm->subscribe(".*", [&](const std::string& ch, const uint8_t*, size_t) {
    ++m_any;
    m_batch += ch == channel::kBatch;
  }, 100);
  // A plain LCM on the bulk URL does see it: the batches really travel on port + 1.
  lcm::LCM raw(bulk_lcm_url(url));
  ASSERT_TRUE(raw.good());
  struct Count {
    int n = 0;
    void on(const lcm::ReceiveBuffer*, const std::string&) { ++n; }
  } raw_count;
  raw.subscribe(channel::kBatch, &Count::on, &raw_count);
  int& raw_batch = raw_count.n;
  auto spin_raw = [&] { raw.handleTimeout(0); };
  heartbeat_t m;
  for (int i = 0; i < 3; ++i) {
    pub.publish(channel::kBatch, m);
    pub.publish(channel::kStats, m);
  }
  ASSERT_TRUE(spin_until({&batches, &monitor}, spin_raw,
                         [&] { return b_batch == 3 && b_stats == 3 && m_any == 3 && raw_batch == 3; }))
      << b_batch << " " << b_stats << " " << m_any << " " << raw_batch;
  EXPECT_EQ(m_batch, 0);
  // Unsubscribed: the bulk bus is closed for that process, the others are unaffected.
  batches.unsubscribe(sub);
  pub.publish(channel::kBatch, m);
  pub.publish(channel::kStats, m);
  ASSERT_TRUE(spin_until({&batches, &monitor}, spin_raw, [&] { return b_stats == 4 && raw_batch == 4; }));
  for (int i = 0; i < 20; ++i) batches.spin_once(5);
  EXPECT_EQ(b_batch, 3);
  EXPECT_EQ(m_batch, 0);
}

}  // namespace
}  // namespace lane
