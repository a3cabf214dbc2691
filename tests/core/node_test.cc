// Typed node over the in-memory transport: header filled, decode errors counted, handler
// exceptions surface from spin_once (not through the transport callback), queue bound honoured.
#include <gtest/gtest.h>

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

}  // namespace
}  // namespace lane
