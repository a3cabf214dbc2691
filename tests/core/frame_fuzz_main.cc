// lane-frame-fuzz: a hostile peer below LCM (issue 48). Writes raw UDP datagrams to the groups
// and ports of both buses of an udpm URL, not through lcm_publish, whose framing is always well
// formed: LC02/LC03 headers with every length, offset, count and sequence field at its edges,
// truncations at every byte, channel names without a NUL or random ones, fragment storms of
// messages that never complete (from many source ports, each a new fragment buffer), and floods
// of complete messages at the size limit on the system's own channels (they pass the framing
// and must be held within max_queue_bytes, then be refused by the MAC). Prints one JSON line:
// datagrams sent, per kind.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <map>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "core/bus/channels.h"
#include "core/cli.h"
#include "core/log.h"
#include "core/signals.h"
#include "core/bus/transport.h"

namespace lane {
namespace {

constexpr uint32_t kShortMagic = 0x4c433032;  // "LC02"
constexpr uint32_t kLongMagic = 0x4c433033;   // "LC03"
constexpr size_t kMaxDatagram = 65507;        // IPv4 UDP payload

struct Target {
  sockaddr_in addr{};
};

// Group address and port of a udpm:// URL.
Target parse_udpm(const std::string& url) {
  const std::string scheme = "udpm://";
  if (url.compare(0, scheme.size(), scheme) != 0) throw std::runtime_error("lane-frame-fuzz needs a udpm:// URL, got '" + url + "'");
  std::string addr = url.substr(scheme.size(), url.find('?') - scheme.size());
  const size_t colon = addr.rfind(':');
  Target t;
  t.addr.sin_family = AF_INET;
  t.addr.sin_port = htons(colon == std::string::npos ? 7667 : std::stoi(addr.substr(colon + 1)));
  if (inet_aton(addr.substr(0, colon).c_str(), &t.addr.sin_addr) == 0) throw std::runtime_error("bad group in '" + url + "'");
  return t;
}

void put32(std::vector<uint8_t>& b, uint32_t v) {
  for (int i = 3; i >= 0; --i) b.push_back(uint8_t(v >> (8 * i)));
}
void put16(std::vector<uint8_t>& b, uint16_t v) {
  b.push_back(uint8_t(v >> 8));
  b.push_back(uint8_t(v));
}

class Fuzzer {
 public:
  Fuzzer(std::vector<Target> targets, uint64_t seed, size_t max_message) : targets_(std::move(targets)), rng_(seed), max_message_(max_message) {
    channels_ = {channel::kTransition, channel::kAck,   channel::kBatchRequest, channel::kBatch,
                 channel::kPolicy,     channel::kBonus, channel::kEmbedder,     channel::kEpisode,
                 channel::kStats,      channel::kHeartbeat, channel::kControl,  channel::kPriority};
    fd_ = socket(AF_INET, SOCK_DGRAM, 0);
    if (fd_ < 0) throw std::runtime_error("socket: cannot open a UDP socket");
    unsigned char ttl = 0;  // never beyond this host (CONVENTIONS.md)
    setsockopt(fd_, IPPROTO_IP, IP_MULTICAST_TTL, &ttl, sizeof(ttl));
  }
  ~Fuzzer() {
    if (fd_ >= 0) close(fd_);
  }

  // One datagram of a kind chosen in turn.
  void step() {
    static const char* kinds[] = {"long_truncated", "long_fields", "short_no_nul", "short_truncated",
                                  "random_channel", "fragment_storm", "max_size_flood", "random_bytes"};
    const size_t k = n_++ % std::size(kinds);
    std::vector<uint8_t> d;
    int fd = fd_;
    switch (k) {
      case 0: d = long_truncated(); break;
      case 1: d = long_fields(); break;
      case 2: d = short_no_nul(); break;
      case 3: d = short_truncated(); break;
      case 4: d = random_channel(); break;
      case 5: d = storm_first_fragment(); fd = storm_socket(); break;
      case 6: d = max_size_message(); break;
      default: d = random_bytes(); break;
    }
    for (const Target& t : targets_) sendto(fd, d.data(), d.size(), 0, reinterpret_cast<const sockaddr*>(&t.addr), sizeof(t.addr));
    ++sent_[kinds[k]];
  }

  void print() const {
    std::string s = "{\"bench\":\"frame_fuzz\",\"sent\":{";
    bool first = true;
    for (auto& [k, v] : sent_) {
      s += (first ? "\"" : ",\"") + k + "\":" + std::to_string(v);
      first = false;
    }
    std::printf("%s}}\n", s.c_str());
  }

 private:
  uint32_t edge32() {
    static const uint32_t e[] = {0, 1, 19, 20, 65487, 65535, 65536, 0x7FFFFFFF, 0x80000000u, 0xFFFFFF00u, 0xFFFFFFFEu, 0xFFFFFFFFu};
    return rng_() % 3 == 0 ? uint32_t(rng_()) : e[rng_() % std::size(e)];
  }
  uint16_t edge16() {
    static const uint16_t e[] = {0, 1, 2, 0x7FFF, 0x8000, 0xFFFE, 0xFFFF};
    return rng_() % 3 == 0 ? uint16_t(rng_()) : e[rng_() % std::size(e)];
  }
  const std::string& real_channel() { return channels_[rng_() % channels_.size()]; }
  void fill(std::vector<uint8_t>& d, size_t n) {
    for (size_t i = 0; i < n; ++i) d.push_back(uint8_t(rng_()));
  }
  std::vector<uint8_t> long_header(uint32_t seq, uint32_t size, uint32_t off, uint16_t no, uint16_t count) {
    std::vector<uint8_t> d;
    put32(d, kLongMagic);
    put32(d, seq);
    put32(d, size);
    put32(d, off);
    put16(d, no);
    put16(d, count);
    return d;
  }
  void channel_into(std::vector<uint8_t>& d, const std::string& ch, bool nul) {
    d.insert(d.end(), ch.begin(), ch.end());
    if (nul) d.push_back(0);
  }

  // An LC03 header cut at every length below its 20 bytes, then past it into the channel.
  std::vector<uint8_t> long_truncated() {
    auto d = long_header(uint32_t(rng_()), edge32(), edge32(), edge16(), edge16());
    channel_into(d, real_channel(), true);
    fill(d, 64);
    d.resize(cut_++ % 48);
    return d;
  }
  // Every field of a fragment at its edges, first fragments carrying a real channel.
  std::vector<uint8_t> long_fields() {
    const uint16_t no = rng_() % 2 ? 0 : edge16();
    auto d = long_header(edge32(), edge32(), edge32(), no, edge16());
    if (no == 0) channel_into(d, real_channel(), rng_() % 4 != 0);
    fill(d, rng_() % 3 == 0 ? kMaxDatagram - d.size() : rng_() % 2000);
    return d;
  }
  // LC02 whose channel (a real name) has no NUL before the datagram ends.
  std::vector<uint8_t> short_no_nul() {
    std::vector<uint8_t> d;
    put32(d, kShortMagic);
    put32(d, edge32());
    const std::string& ch = real_channel();
    channel_into(d, ch, false);
    d.resize(8 + 1 + rng_() % ch.size());
    return d;
  }
  // A well-framed LC02 on a real channel with a random body, cut at every byte.
  std::vector<uint8_t> short_truncated() {
    std::vector<uint8_t> d;
    put32(d, kShortMagic);
    put32(d, uint32_t(rng_()));
    channel_into(d, real_channel(), true);
    fill(d, 300);
    d.resize(cut_++ % d.size());
    return d;
  }
  // Names nobody subscribes to, each new (LCM caches channel names it has seen).
  std::vector<uint8_t> random_channel() {
    std::vector<uint8_t> d;
    put32(d, kShortMagic);
    put32(d, uint32_t(rng_()));
    std::string ch = "FUZZ_" + std::to_string(rng_());
    channel_into(d, ch, true);
    fill(d, 32);
    return d;
  }
  // The first fragment of a message at the size limit that never completes.
  std::vector<uint8_t> storm_first_fragment() {
    const uint32_t size = uint32_t(max_message_);
    const uint16_t count = uint16_t(std::min<size_t>(65535, size / 60000 + 2));
    auto d = long_header(uint32_t(rng_()), size, 0, 0, count);
    channel_into(d, real_channel(), true);
    fill(d, 1000);
    return d;
  }
  // Fragment buffers are kept per source address: a new source port for every few storms.
  int storm_socket() {
    if (storm_fds_.size() < 256) {
      int fd = socket(AF_INET, SOCK_DGRAM, 0);
      unsigned char ttl = 0;
      setsockopt(fd, IPPROTO_IP, IP_MULTICAST_TTL, &ttl, sizeof(ttl));
      storm_fds_.push_back(fd);
      return fd;
    }
    return storm_fds_[rng_() % storm_fds_.size()];
  }
  // A complete, well-framed message as large as one datagram on a real channel.
  std::vector<uint8_t> max_size_message() {
    std::vector<uint8_t> d;
    put32(d, kShortMagic);
    put32(d, uint32_t(rng_()));
    channel_into(d, real_channel(), true);
    fill(d, 65499 - d.size());
    return d;
  }
  std::vector<uint8_t> random_bytes() {
    std::vector<uint8_t> d;
    put32(d, rng_() % 2 ? kShortMagic : kLongMagic);
    fill(d, rng_() % 1500);
    return d;
  }

  std::vector<Target> targets_;
  std::mt19937_64 rng_;
  size_t max_message_;
  std::vector<std::string> channels_;
  int fd_ = -1;
  std::vector<int> storm_fds_;
  size_t n_ = 0, cut_ = 0;
  std::map<std::string, uint64_t> sent_;
};

}  // namespace
}  // namespace lane

int main(int argc, char** argv) {
  CLI::App app{"Send raw, hostile LCM UDP framing to both buses of a udpm URL (a hostile peer for tests)", "lane-frame-fuzz"};
  lane::CommonOptions common;
  lane::add_transport_options(app, common);
  double rate = 2000, seconds = 10;
  uint64_t seed = 1;
  app.add_option("--rate", rate, "datagrams per second (to each bus)")->check(CLI::Range(1.0, 1000000.0));
  app.add_option("--seconds", seconds, "how long to send")->check(CLI::Range(0.1, 36000.0));
  app.add_option("--seed", seed, "seed of the datagrams");
  return lane::run_cli(app, argc, argv, [&] {
    lane::init_logging("lane-frame-fuzz", common.log_level);
    lane::install_stop_handlers();
    const std::string url = lane::lcm_url(common.lcm_url);
    std::vector<lane::Target> targets = {lane::parse_udpm(url)};
    const std::string bulk = lane::bulk_lcm_url(url);
    if (!bulk.empty()) targets.push_back(lane::parse_udpm(bulk));
    lane::Fuzzer f(targets, seed, lane::url_size_option(url, "max_message_size", lane::kMainMaxMessage));
    const auto start = std::chrono::steady_clock::now();
    const auto period = std::chrono::duration<double>(1.0 / rate);
    auto next = start;
    while (!lane::stop_requested() && std::chrono::steady_clock::now() - start < std::chrono::duration<double>(seconds)) {
      f.step();
      next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
      std::this_thread::sleep_until(next);
    }
    f.print();
    return 0;
  });
}
