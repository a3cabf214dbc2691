// The tcpq hub against the patched LCM's own tcpq clients on loopback (run inside scripts/netns,
// ctest tools_tcpq_hub): messages reach their subscribers; a client that subscribes to
// everything and never reads is dropped once its queue is full, and the others never wait for
// it; frames with a bad channel length, payload length, type or regex close their sender only;
// a taken port is a one-line error.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <lcm/lcm-cpp.hpp>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <thread>
#include <vector>

#include "tools/tcpq_hub.h"

namespace lane {
namespace {

void put32(std::vector<uint8_t>& b, uint32_t v) {
  for (int i = 3; i >= 0; --i) b.push_back(uint8_t(v >> (8 * i)));
}

// A raw client: the handshake, then whatever bytes a test sends.
struct RawClient {
  int fd = -1;
  explicit RawClient(int port, int rcvbuf = 0, uint32_t magic = 0x287617fb) {
    fd = socket(AF_INET, SOCK_STREAM, 0);
    if (rcvbuf) setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof(rcvbuf));
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(uint16_t(port));
    inet_aton("127.0.0.1", &a.sin_addr);
    EXPECT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
    std::vector<uint8_t> hello;
    put32(hello, magic);
    put32(hello, 0x0100);
    send(hello);
  }
  ~RawClient() { close(fd); }
  void send(const std::vector<uint8_t>& b) { ASSERT_EQ(::send(fd, b.data(), b.size(), MSG_NOSIGNAL), ssize_t(b.size())); }
  void subscribe(const std::string& re) {
    std::vector<uint8_t> b;
    put32(b, 2);
    put32(b, uint32_t(re.size()));
    b.insert(b.end(), re.begin(), re.end());
    send(b);
  }
  // True once the hub has closed the connection (reads and discards what arrives meanwhile).
  bool closed_within(double s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(s);
    std::vector<uint8_t> buf(1 << 16);
    while (std::chrono::steady_clock::now() < end) {
      const ssize_t n = recv(fd, buf.data(), buf.size(), MSG_DONTWAIT);
      if (n == 0) return true;
      if (n < 0 && errno != EAGAIN) return true;
      if (n < 0) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return false;
  }
};

class HubTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::getenv("LANE_IN_NETNS")) GTEST_SKIP() << "sockets: run inside scripts/netns";
    TcpqHubOptions o;
    o.port = 0;
    o.max_message = 200000;
    o.max_client_queue = 4 << 20;
    hub = std::make_unique<TcpqHub>(o);
    thread = std::thread([this] { hub->run([this] { return stop.load(); }); });
    url = "tcpq://127.0.0.1:" + std::to_string(hub->port());
  }
  void TearDown() override {
    stop = true;
    if (thread.joinable()) thread.join();
  }
  std::unique_ptr<TcpqHub> hub;
  std::thread thread;
  std::atomic<bool> stop{false};
  std::string url;
};

struct Count {
  int n = 0;
  size_t bytes = 0;
  void on(const lcm::ReceiveBuffer* r, const std::string&) {
    ++n;
    bytes += r->data_size;
  }
};

bool handle_until(lcm::LCM& l, const std::function<bool()>& done, double s = 5) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(s);
  while (!done() && std::chrono::steady_clock::now() < end) l.handleTimeout(10);
  return done();
}

TEST_F(HubTest, ASilentClientIsDroppedAndNobodyWaitsForIt) {
  lcm::LCM pub(url), sub(url);
  ASSERT_TRUE(pub.good() && sub.good());
  Count got;
  sub.subscribe("LANE_X", &Count::on, &got);
  RawClient silent(hub->port(), 4096);
  silent.subscribe(".*");
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // subscriptions reach the hub
  std::vector<uint8_t> payload(100000, 7);
  // 30 MB: more than the silent client's 4 MiB of queue and the kernel's socket buffers.
  for (int i = 0; i < 300; ++i) {
    ASSERT_EQ(pub.publish("LANE_X", payload.data(), unsigned(payload.size())), 0);
    ASSERT_TRUE(handle_until(sub, [&] { return got.n == i + 1; })) << "message " << i << " stalled";
  }
  EXPECT_EQ(got.bytes, 300u * payload.size());
  EXPECT_TRUE(silent.closed_within(2.0));
  EXPECT_EQ(hub->stats().dropped_slow, 1u);
}

TEST_F(HubTest, BadFramesCloseTheirSenderOnly) {
  lcm::LCM pub(url), sub(url);
  Count got;
  sub.subscribe("LANE_.*", &Count::on, &got);
  Count other;
  sub.subscribe("OTHER", &Count::on, &other);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  auto frame = [](uint32_t type, uint32_t len, uint32_t data_len) {
    std::vector<uint8_t> b;
    put32(b, type);
    put32(b, len);
    for (uint32_t i = 0; i < std::min<uint32_t>(len, 70); ++i) b.push_back('A');
    put32(b, data_len);
    return b;
  };
  {
    RawClient c(hub->port());
    c.send(frame(1, 1000, 4));  // channel longer than 63
    EXPECT_TRUE(c.closed_within(2.0));
  }
  {
    RawClient c(hub->port());
    c.send(frame(1, 6, 0xFFFFFFF0u));  // payload over max_message
    EXPECT_TRUE(c.closed_within(2.0));
  }
  {
    RawClient c(hub->port());
    c.send(frame(9, 6, 0));  // unknown type
    EXPECT_TRUE(c.closed_within(2.0));
  }
  {
    RawClient c(hub->port());
    c.subscribe("(a*)*b");  // nested repetition: refused, never matched
    EXPECT_TRUE(c.closed_within(2.0));
  }
  {
    RawClient c(hub->port(), 0, 0x12345678);  // not the client magic
    EXPECT_TRUE(c.closed_within(2.0));
  }
  EXPECT_EQ(hub->stats().dropped_bad_frame, 5u);
  uint8_t one = 1;
  ASSERT_EQ(pub.publish("LANE_Y", &one, 1), 0);
  ASSERT_EQ(pub.publish("NOT_LANE_Y", &one, 1), 0);  // matches neither pattern as a whole
  ASSERT_EQ(pub.publish("OTHER", &one, 1), 0);
  EXPECT_TRUE(handle_until(sub, [&] { return got.n == 1 && other.n == 1; }));
  for (int i = 0; i < 20; ++i) sub.handleTimeout(5);
  EXPECT_EQ(got.n, 1);
  EXPECT_EQ(other.n, 1);
}

TEST(TcpqHub, ATakenPortIsAOneLineError) {
  if (!std::getenv("LANE_IN_NETNS")) GTEST_SKIP() << "sockets: run inside scripts/netns";
  TcpqHubOptions o;
  o.port = 0;
  TcpqHub first(o);
  o.port = first.port();
  try {
    TcpqHub second(o);
    ADD_FAILURE() << "two hubs on one port";
  } catch (const TcpqHubError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot listen on 127.0.0.1:" + std::to_string(o.port)), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace lane
