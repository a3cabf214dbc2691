// Typed node over the in-memory transport: header filled, decode errors counted, handler
// exceptions surface from spin_once (not through the transport callback), queue bound honoured,
// unsubscribe; the envelope (MAC over channel, encoding and epoch; replay and staleness checks). The LcmBus cases use real LCM and run inside scripts/netns (ctest
// core_lcm_bulk_bus); outside a namespace they skip.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <lcm/lcm-cpp.hpp>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <thread>

#include "core/bus/channels.h"
#include "core/bus/node.h"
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
  EXPECT_EQ(g.check(0, "CH", "a", 1, 5, 100'000'000), V::kFresh);
  EXPECT_EQ(g.check(0, "CH", "a", 1, 5, 100'000'000), V::kReplayed);  // repeated
  EXPECT_EQ(g.check(0, "CH", "a", 1, 4, 100'000'000), V::kReplayed);  // older
  EXPECT_EQ(g.check(0, "CH", "a", 1, 9, 100'000'000), V::kFresh);     // gaps are fine (loss, other channels)
  EXPECT_EQ(g.check(0, "CH", "a", 2, 0, 100'000'000), V::kFresh);     // a restarted sender: a new epoch
  EXPECT_EQ(g.check(1, "CH", "a", 1, 3, 100'000'000), V::kFresh);     // another subscription keeps its own
  EXPECT_EQ(g.check(0, "CH", "b", 1, 0, 90'000'000), V::kFresh);      // stamped 10 s before start: within skew
  EXPECT_EQ(g.check(0, "CH", "c", 1, 0, 89'999'999), V::kStale);      // a capture from before this process
  EXPECT_EQ(g.streams(), 4u);
  EXPECT_EQ(g.check(0, "CH", "d", 1, 0, 100'000'000), V::kFresh);     // over capacity: the least recent forgotten
  EXPECT_LE(g.streams(), 4u);
  EXPECT_EQ(g.check(0, "CH", "b", 1, 0, 100'000'000), V::kReplayed);  // the recent ones are kept
  EXPECT_EQ(g.check(0, "CH", "a", 1, 9, 100'000'000), V::kFresh);     // the forgotten one starts over (SECURITY.md)
}

TEST(ReplayGuard, ALateSubscriptionInheritsWhatTheProcessHasSeenOnItsChannel) {
  ReplayGuard g(/*start_us=*/100'000'000, /*max_skew_us=*/10'000'000);
  using V = ReplayGuard::Verdict;
  g.open(0, "HB");
  EXPECT_EQ(g.check(0, "HB", "actor-3", 7, 40, 101'000'000), V::kFresh);
  EXPECT_EQ(g.check(0, "OTHER", "actor-3", 7, 41, 101'000'000), V::kFresh);
  // Opened after seq 40 was seen on HB: a copy of it (captured, replayed) is refused, seq 41 of
  // the same stream on HB is taken; nothing is inherited from another channel.
  g.open(1, "HB");
  EXPECT_EQ(g.check(1, "HB", "actor-3", 7, 40, 101'000'000), V::kReplayed);
  EXPECT_EQ(g.check(1, "HB", "actor-3", 7, 41, 102'000'000), V::kFresh);
  g.open(2, "ELSE");
  EXPECT_EQ(g.check(2, "ELSE", "actor-3", 7, 40, 101'000'000), V::kFresh);
  // Two subscriptions open at once both get the same message once.
  EXPECT_EQ(g.check(0, "HB", "actor-3", 7, 42, 103'000'000), V::kFresh);
  EXPECT_EQ(g.check(1, "HB", "actor-3", 7, 42, 103'000'000), V::kFresh);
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

TEST(Transport, BusLimitsAreAddedWhereTheUrlNamesNone) {
  EXPECT_EQ(with_bus_limits("udpm://239.1.2.3:9000?ttl=0", 1000, 5000),
            "udpm://239.1.2.3:9000?ttl=0&max_message_size=1000&max_queue_bytes=5000");
  EXPECT_EQ(with_bus_limits("udpm://239.1.2.3:9000", 1000, 5000),
            "udpm://239.1.2.3:9000?max_message_size=1000&max_queue_bytes=5000");
  // The URL's own values win; tcpq has no receive queue of its own (it reads in handle()).
  EXPECT_EQ(with_bus_limits("udpm://239.1.2.3?max_message_size=64k", 1000, 5000),
            "udpm://239.1.2.3?max_message_size=64k&max_queue_bytes=5000");
  EXPECT_EQ(with_bus_limits("tcpq://127.0.0.1:7700", 1000, 5000), "tcpq://127.0.0.1:7700?max_message_size=1000");
  // Only the hardened providers; a limit that is not a size is refused, not ignored.
  EXPECT_THROW(with_bus_limits("mpudpm://239.1.2.3:9000", 1000, 5000), TransportError);
  EXPECT_THROW(with_bus_limits("file:///tmp/x.log", 1000, 5000), TransportError);
  EXPECT_THROW(with_bus_limits("udpm://239.1.2.3?max_queue_bytes=-1", 1000, 5000), TransportError);
  EXPECT_EQ(url_size_option("udpm://a?max_message_size=64k", "max_message_size", 7), 65536u);
  EXPECT_EQ(url_size_option("udpm://a?x=1&max_message_size=2M", "max_message_size", 7), 2097152u);
  EXPECT_EQ(url_size_option("udpm://a?max_message_size=1G", "max_message_size", 7), 1073741824u);
  EXPECT_EQ(url_size_option("udpm://a?ttl=0", "max_message_size", 7), 7u);
  for (const char* bad : {"", "0", "k", "12x", "1.5M", "-3", "99999999999999999999"})
    EXPECT_THROW(url_size_option(std::string("udpm://a?max_message_size=") + bad, "max_message_size", 7), TransportError)
        << bad;
  // The defaults cover what the system sends: a 512-px two-camera transition, one batch chunk.
  EXPECT_GE(kMainMaxMessage, size_t(512) * 512 * 3 * 2 + 4096);
  EXPECT_GE(kBulkMaxMessage, size_t(60000) + 4096);
}

TEST(Node, AMessageOfAnotherRunNeverVerifies) {
  // One key file shared by two runs: run A's ack re-sent into run B is refused (issue 48).
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport ta(bus), tb(bus), tspy(bus);
  const MacKey file_key = MacKey::generate();
  Node a(ta, "replay", file_key.for_run(std::string(32, 'a'))), b(tb, "actor-0", file_key.for_run(std::string(32, 'b')));
  Capture cap;
  cap.attach(tspy, "ACK");
  int got = 0;
  b.subscribe<control_t>("ACK", [&](const control_t&) { ++got; }, 100);
  control_t c;
  c.command = "ack";
  a.publish("ACK", c);
  tspy.handle(0);
  ASSERT_EQ(cap.msgs.size(), 1u);
  tb.publish("ACK", cap.msgs[0].second.data(), cap.msgs[0].second.size());
  b.spin_once(0);
  EXPECT_EQ(got, 0);
  EXPECT_EQ(b.rejected(Reject::kBadMac), 2u);
  // The same run id on both sides verifies.
  Node a2(ta, "replay", file_key.for_run(std::string(32, 'b')));
  a2.publish("ACK", c);
  b.spin_once(0);
  EXPECT_EQ(got, 1);
}

TEST(LcmBus, HostileFramingIsCountedAndNeverDelivered) {
  if (!std::getenv("LANE_IN_NETNS")) GTEST_SKIP() << "real LCM: run inside scripts/netns";
  const std::string url = "udpm://239.255.76.67:7671?ttl=0";
  auto t = make_lcm_transport(url);
  int delivered = 0;
  t->subscribe("LANE_X", [&](const std::string&, const uint8_t*, size_t) { ++delivered; }, 100);
  t->subscribe(channel::kBatch, [&](const std::string&, const uint8_t*, size_t) { ++delivered; }, 100);
  // Raw datagrams, as any host can send them: a fragment shorter than its header, an LC02 whose
  // channel has no NUL, and on the bulk bus one over its 128 KiB limit.
  int fd = socket(AF_INET, SOCK_DGRAM, 0);
  unsigned char ttl = 0;
  setsockopt(fd, IPPROTO_IP, IP_MULTICAST_TTL, &ttl, sizeof(ttl));
  auto send_to = [&](int port, std::vector<uint8_t> d) {
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(port);
    inet_aton("239.255.76.67", &to.sin_addr);
    ASSERT_EQ(sendto(fd, d.data(), d.size(), 0, reinterpret_cast<sockaddr*>(&to), sizeof(to)), ssize_t(d.size()));
  };
  send_to(7671, {'L', 'C', '0', '3', 0, 0, 0, 1, 0, 0, 0, 100, 0, 0});
  send_to(7671, {'L', 'C', '0', '2', 0, 0, 0, 2, 'L', 'A', 'N', 'E', '_', 'X'});
  std::vector<uint8_t> big = {'L', 'C', '0', '3', 0, 0, 0, 3, 0, 0x10, 0, 0, 0, 0, 0, 0, 0, 0, 0, 20};
  for (char ch : std::string(channel::kBatch)) big.push_back(uint8_t(ch));
  big.push_back(0);
  big.resize(1000, 7);
  send_to(7672, big);
  close(fd);
  const double end = mono_s() + 2.0;
  Transport::FramingRejects r;
  while (mono_s() < end) {
    t->handle(5);
    r = t->framing_rejects();
    if (r.malformed >= 2 && r.oversize >= 1) break;
  }
  EXPECT_EQ(delivered, 0);
  EXPECT_EQ(r.malformed, 2u);
  EXPECT_EQ(r.oversize, 1u);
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
