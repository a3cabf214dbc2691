// Typed node over the in-memory transport: header filled, decode errors counted, handler
// exceptions surface from spin_once (not through the transport callback), queue bound honoured,
// unsubscribe; the envelope (MAC over channel, encoding and epoch; replay and staleness checks). The LcmBus cases use real LCM and run inside scripts/netns (ctest
// core_lcm_bulk_bus); outside a namespace they skip.
#include <gtest/gtest.h>

#include <lcm/lcm-cpp.hpp>

#include <chrono>
#include <cstdlib>
#include <thread>

#include "core/channels.h"
#include "core/node.h"
#include "lane/control_t.hpp"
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
  EXPECT_EQ(b.rejected("S"), 2u);
  EXPECT_EQ(b.rejected(), 2u);
  EXPECT_EQ(b.rejected(Reject::kUndecodable), 2u);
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

// The bytes a node puts on the bus for one message, captured off an in-memory bus.
struct Capture {
  std::vector<std::pair<std::string, std::vector<uint8_t>>> msgs;
  void attach(MemoryTransport& t, const std::string& channel) {
    t.subscribe(channel, [this](const std::string& ch, const uint8_t* d, size_t n) {
      msgs.emplace_back(ch, std::vector<uint8_t>(d, d + n));
    }, 1000);
  }
};

TEST(Envelope, TrailerLayoutAndMacCoverage) {
  std::array<uint8_t, 32> kb{};
  for (int i = 0; i < 32; ++i) kb[i] = static_cast<uint8_t>(i);
  MacKey key(kb);
  std::vector<uint8_t> buf = {'a', 'b'};
  seal_envelope("CH", buf, 0x0102030405060708ull, &key);
  ASSERT_EQ(buf.size(), 2 + kTrailerBytes);
  EXPECT_EQ(buf[2], 0x08);  // epoch little-endian
  EXPECT_EQ(buf[9], 0x01);
  EXPECT_EQ(std::string(buf.end() - 4, buf.end()), "LNS2");
  // [epoch 8][nonce 24][mac 16]: the MAC is the key's tag (mac.h) of "CH" 0x00 "ab" epoch under
  // the nonce that follows the epoch.
  const uint8_t* nonce = buf.data() + 2 + 8;
  Mac want = key.tag(nonce, {{"CH", 2}, {"\0", 1}, {"ab", 2}, {buf.data() + 2, 8}});
  EXPECT_TRUE(std::equal(want.begin(), want.end(), buf.begin() + 2 + 8 + kNonceBytes));
  std::vector<uint8_t> again = {'a', 'b'};
  seal_envelope("CH", again, 0x0102030405060708ull, &key);
  EXPECT_FALSE(std::equal(again.begin() + 10, again.begin() + 10 + kNonceBytes, nonce));  // a fresh nonce each time
  auto ok = open_envelope("CH", buf.data(), buf.size(), &key);
  EXPECT_EQ(ok.verdict, EnvelopeVerdict::kOk);
  EXPECT_EQ(ok.body_size, 2u);
  EXPECT_EQ(ok.epoch, 0x0102030405060708ull);
  EXPECT_EQ(open_envelope("CH2", buf.data(), buf.size(), &key).verdict, EnvelopeVerdict::kBadMac);  // other channel
  for (size_t i = 0; i + 4 < buf.size(); ++i) {  // any flipped bit before the magic: refused
    auto b = buf;
    b[i] ^= 0x10;
    EXPECT_EQ(open_envelope("CH", b.data(), b.size(), &key).verdict, EnvelopeVerdict::kBadMac) << i;
  }
  EXPECT_EQ(open_envelope("CH", buf.data(), kTrailerBytes - 1, &key).verdict, EnvelopeVerdict::kMalformed);
  std::vector<uint8_t> plain = {'a', 'b'};
  seal_envelope("CH", plain, 7, nullptr);
  EXPECT_EQ(std::string(plain.end() - 4, plain.end()), "LNU2");
  EXPECT_EQ(open_envelope("CH", plain.data(), plain.size(), &key).verdict, EnvelopeVerdict::kUnsigned);
  EXPECT_EQ(open_envelope("CH", plain.data(), plain.size(), nullptr).verdict, EnvelopeVerdict::kOk);
  EXPECT_EQ(open_envelope("CH", buf.data(), buf.size(), nullptr).verdict, EnvelopeVerdict::kOk);  // keyless: no check
}

TEST(ReplayGuard, HighestSeqPerStreamAndStaleStarts) {
  ReplayGuard g(/*start_us=*/100'000'000, /*max_skew_us=*/10'000'000, /*capacity=*/4);
  using V = ReplayGuard::Verdict;
  EXPECT_EQ(g.check(0, "a", 1, 5, 100'000'000), V::kFresh);
  EXPECT_EQ(g.check(0, "a", 1, 5, 100'000'000), V::kReplayed);  // repeated
  EXPECT_EQ(g.check(0, "a", 1, 4, 100'000'000), V::kReplayed);  // older
  EXPECT_EQ(g.check(0, "a", 1, 9, 100'000'000), V::kFresh);     // gaps are fine (loss, other channels)
  EXPECT_EQ(g.check(0, "a", 2, 0, 100'000'000), V::kFresh);     // a restarted sender: a new epoch
  EXPECT_EQ(g.check(1, "a", 1, 3, 100'000'000), V::kFresh);     // another subscription keeps its own
  EXPECT_EQ(g.check(0, "b", 1, 0, 90'000'000), V::kFresh);      // stamped 10 s before start: within skew
  EXPECT_EQ(g.check(0, "c", 1, 0, 89'999'999), V::kStale);      // a capture from before this process
  EXPECT_EQ(g.streams(), 4u);
  EXPECT_EQ(g.check(0, "d", 1, 0, 100'000'000), V::kFresh);     // over capacity: the least recent forgotten
  EXPECT_LE(g.streams(), 4u);
  EXPECT_EQ(g.check(0, "b", 1, 0, 100'000'000), V::kReplayed);  // the recent ones are kept
  EXPECT_EQ(g.check(0, "a", 1, 9, 100'000'000), V::kFresh);     // the forgotten one starts over (SECURITY.md)
}

TEST(Node, SignedBusRefusesForgedTamperedReplayedAndStale) {
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport ta(bus), tb(bus), tspy(bus);
  MacKey key = MacKey::generate();
  Node a(ta, "a", key), b(tb, "b", key);
  Capture cap;
  cap.attach(tspy, "CTL");
  std::vector<control_t> got;
  b.subscribe<control_t>("CTL", [&](const control_t& m) { got.push_back(m); }, 100);
  control_t c;
  c.command = "shutdown";
  a.publish("CTL", c);
  b.spin_once(0);
  tspy.handle(0);
  ASSERT_EQ(got.size(), 1u);
  ASSERT_EQ(cap.msgs.size(), 1u);
  const auto genuine = cap.msgs[0].second;
  // Replayed as captured: refused.
  ta.publish("CTL", genuine.data(), genuine.size());
  // Tampered (the command's last byte): refused.
  auto t = genuine;
  t[t.size() - kTrailerBytes - 6] ^= 1;
  ta.publish("CTL", t.data(), t.size());
  // Forged by a node with another key, and by one without a key: refused.
  Node mallory(ta, "a", MacKey::generate()), plain(ta, "a");
  mallory.publish("CTL", c);
  plain.publish("CTL", c);
  // The raw LCM encoding without an envelope: refused.
  ta.publish("CTL", genuine.data(), genuine.size() - kTrailerBytes);
  b.spin_once(0);
  EXPECT_EQ(got.size(), 1u);
  EXPECT_EQ(b.rejected(Reject::kReplayed), 1u);
  EXPECT_EQ(b.rejected(Reject::kBadMac), 2u);
  EXPECT_EQ(b.rejected(Reject::kUnsigned), 1u);
  EXPECT_EQ(b.rejected(Reject::kUndecodable), 1u);
  EXPECT_EQ(b.rejected("CTL"), 5u);
  // The genuine sender goes on; a receiver started after the capture refuses it as stale.
  a.publish("CTL", c);
  b.spin_once(0);
  EXPECT_EQ(got.size(), 2u);
  Node late(tb, "late", key, /*max_skew_s=*/0.0);
  int late_got = 0;
  late.subscribe<control_t>("CTL", [&](const control_t&) { ++late_got; }, 100);
  std::this_thread::sleep_for(std::chrono::milliseconds(2));
  ta.publish("CTL", genuine.data(), genuine.size());
  late.spin_once(0);
  EXPECT_EQ(late_got, 0);
  EXPECT_EQ(late.rejected(Reject::kStale), 1u);
  a.publish("CTL", c);  // a fresh message of the same (unseen) stream is taken
  late.spin_once(0);
  EXPECT_EQ(late_got, 1);
}

TEST(Node, EpochsAreRandomPerNodeAndSeenByHandlers) {
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport ta(bus), tb(bus);
  Node a1(ta, "a"), a2(ta, "a"), b(tb, "b");
  EXPECT_NE(a1.epoch(), a2.epoch());
  EXPECT_NE(a1.epoch(), 0u);
  std::vector<uint64_t> epochs;
  b.subscribe<heartbeat_t>("HB", [&](const heartbeat_t&) { epochs.push_back(b.handled_epoch()); }, 10);
  heartbeat_t m;
  a1.publish("HB", m);
  a2.publish("HB", m);  // same sender, same seq 0, another process: its own stream
  b.spin_once(0);
  ASSERT_EQ(epochs.size(), 2u);
  EXPECT_EQ(epochs[0], a1.epoch());
  EXPECT_EQ(epochs[1], a2.epoch());
}

TEST(Node, KeylessReceiverTakesSignedAndUnsigned) {
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport ta(bus), tb(bus);
  Node s(ta, "s", MacKey::generate()), u(ta, "u"), r(tb, "r");
  int n = 0;
  r.subscribe<heartbeat_t>("HB", [&](const heartbeat_t&) { ++n; }, 10);
  heartbeat_t m;
  s.publish("HB", m);
  u.publish("HB", m);
  r.spin_once(0);
  EXPECT_EQ(n, 2);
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
