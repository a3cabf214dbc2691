#include "tools/tcpq_hub.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <cctype>
#include <cerrno>
#include <cstring>
#include <deque>
#include <memory>
#include <unordered_map>
#include <vector>

namespace lane {
namespace {

constexpr uint32_t kMagicServer = 0x287617fa;
constexpr uint32_t kMagicClient = 0x287617fb;
constexpr uint32_t kVersion = 0x0100;
constexpr uint32_t kPublish = 1, kSubscribe = 2, kUnsubscribe = 3;
constexpr size_t kMaxChannel = 63;        // LCM_MAX_CHANNEL_NAME_LENGTH
constexpr size_t kMaxRegex = 1024;        // a subscription's pattern
constexpr size_t kMaxCachedChannels = 4096;  // per client: channel -> matches

// A subscription pattern the hub accepts: literal channel characters and ".*" wildcards (what
// the services, lcm-spy and lcm-logger subscribe with). Not a general regex: a hostile client's
// pattern with nested repetition would make a backtracking matcher take exponential time.
bool valid_pattern(const std::string& p) {
  for (size_t i = 0; i < p.size(); ++i) {
    const char c = p[i];
    if (c == '.' && i + 1 < p.size() && p[i + 1] == '*') {
      ++i;
      continue;
    }
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '/')) return false;
  }
  return true;
}

// Whole-channel match of a valid pattern, ".*" matching any run: greedy with one backtrack point,
// O(pattern x channel) at worst.
bool matches(const std::string& p, const std::string& ch) {
  size_t i = 0, j = 0, star = std::string::npos, mark = 0;
  while (j < ch.size()) {
    if (i + 1 < p.size() && p[i] == '.' && p[i + 1] == '*') {
      star = i += 2;
      mark = j;
    } else if (i < p.size() && p[i] == ch[j]) {
      ++i, ++j;
    } else if (star != std::string::npos) {
      i = star;
      j = ++mark;
    } else {
      return false;
    }
  }
  while (i + 1 < p.size() && p[i] == '.' && p[i + 1] == '*') i += 2;
  return i == p.size();
}

uint32_t get32(const uint8_t* p) { return uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | p[3]; }
void put32(std::vector<uint8_t>& b, uint32_t v) {
  for (int i = 3; i >= 0; --i) b.push_back(uint8_t(v >> (8 * i)));
}

void set_nonblocking(int fd) { ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK); }

}  // namespace

struct TcpqHub::Client {
  int fd = -1;
  std::string peer;
  bool greeted = false;         // the client's magic and version read
  std::vector<uint8_t> in;      // bytes received, not parsed yet
  std::deque<std::shared_ptr<const std::vector<uint8_t>>> out;
  size_t out_offset = 0;        // bytes of out.front() already sent
  size_t out_bytes = 0;         // bytes waiting in out
  std::vector<std::string> subs;                  // patterns (valid_pattern)
  std::unordered_map<std::string, bool> wanted;  // channel -> matches a pattern (a cache)

  bool wants(const std::string& channel) {
    auto it = wanted.find(channel);
    if (it != wanted.end()) return it->second;
    bool m = false;
    for (const std::string& s : subs) m = m || matches(s, channel);
    if (wanted.size() < kMaxCachedChannels) wanted.emplace(channel, m);
    return m;
  }
};

TcpqHub::TcpqHub(TcpqHubOptions o) : o_(std::move(o)) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(o_.port));
  if (o_.port < 0 || o_.port > 65535 || ::inet_aton(o_.bind.c_str(), &a.sin_addr) == 0)
    throw TcpqHubError("tcpq hub: bad address " + o_.bind + ":" + std::to_string(o_.port));
  listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0) throw TcpqHubError(std::string("tcpq hub: socket: ") + std::strerror(errno));
  int one = 1;  // SO_REUSEADDR: rebinding after a restart; never SO_REUSEPORT (a second listener)
  ::setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
  if (::bind(listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0 || ::listen(listen_fd_, 64) != 0) {
    const std::string why = std::strerror(errno);
    ::close(listen_fd_);
    throw TcpqHubError("tcpq hub: cannot listen on " + o_.bind + ":" + std::to_string(o_.port) + ": " + why);
  }
  socklen_t len = sizeof(a);
  ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&a), &len);
  port_ = ntohs(a.sin_port);
  set_nonblocking(listen_fd_);
}

TcpqHub::~TcpqHub() {
  for (auto& c : clients_) ::close(c->fd);
  if (listen_fd_ >= 0) ::close(listen_fd_);
}

void TcpqHub::accept_clients() {
  for (;;) {
    sockaddr_in a{};
    socklen_t len = sizeof(a);
    const int fd = ::accept4(listen_fd_, reinterpret_cast<sockaddr*>(&a), &len, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) return;
    int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
    auto c = std::make_unique<Client>();
    c->fd = fd;
    c->peer = std::string(inet_ntoa(a.sin_addr)) + ":" + std::to_string(ntohs(a.sin_port));
    auto hello = std::make_shared<std::vector<uint8_t>>();
    put32(*hello, kMagicServer);
    put32(*hello, kVersion);
    c->out_bytes = hello->size();
    c->out.push_back(std::move(hello));
    clients_.push_back(std::move(c));
    ++stats_.clients;
  }
}

bool TcpqHub::read_from(Client& c) {
  uint8_t buf[65536];
  // At most 1 MiB per wake-up and client: one fast publisher cannot starve the others.
  for (int i = 0; i < 16; ++i) {
    const ssize_t n = ::recv(c.fd, buf, sizeof(buf), 0);
    if (n == 0) return false;
    if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
    c.in.insert(c.in.end(), buf, buf + n);
    if (!parse(c)) {
      ++stats_.dropped_bad_frame;
      spdlog::warn("tcpq hub: closing {}: a bad frame", c.peer);
      return false;
    }
  }
  return true;
}

bool TcpqHub::parse(Client& c) {
  size_t at = 0;
  const uint8_t* p = c.in.data();
  const size_t n = c.in.size();
  if (!c.greeted) {
    if (n < 8) return true;
    if (get32(p) != kMagicClient) return false;
    c.greeted = true;
    at = 8;
  }
  while (n - at >= 8) {
    const uint32_t type = get32(p + at), len = get32(p + at + 4);
    if (type == kPublish) {
      if (len > kMaxChannel) return false;
      if (n - at - 8 < len + 4) break;
      const uint32_t data_len = get32(p + at + 8 + len);
      if (data_len > o_.max_message) return false;
      if (n - at - 12 - len < data_len) break;
      const std::string channel(reinterpret_cast<const char*>(p + at + 8), len);
      if (channel.find('\0') != std::string::npos) return false;
      relay(channel, p + at + 12 + len, data_len);
      ++stats_.messages;
      at += 12 + len + data_len;
    } else if (type == kSubscribe || type == kUnsubscribe) {
      if (len > kMaxRegex) return false;
      if (n - at - 8 < len) break;
      const std::string text(reinterpret_cast<const char*>(p + at + 8), len);
      at += 8 + len;
      c.wanted.clear();
      if (type == kUnsubscribe) {
        for (size_t i = 0; i < c.subs.size(); ++i)
          if (c.subs[i] == text) {
            c.subs.erase(c.subs.begin() + long(i));
            break;
          }
        continue;
      }
      if (c.subs.size() >= o_.max_subscriptions || !valid_pattern(text)) return false;
      c.subs.push_back(text);
    } else {
      return false;
    }
  }
  c.in.erase(c.in.begin(), c.in.begin() + long(at));
  return true;
}

void TcpqHub::relay(const std::string& channel, const uint8_t* data, size_t size) {
  std::shared_ptr<std::vector<uint8_t>> frame;
  for (auto& c : clients_) {
    if (c->fd < 0 || !c->wants(channel)) continue;
    if (!frame) {
      frame = std::make_shared<std::vector<uint8_t>>();
      frame->reserve(12 + channel.size() + size);
      put32(*frame, kPublish);
      put32(*frame, uint32_t(channel.size()));
      frame->insert(frame->end(), channel.begin(), channel.end());
      put32(*frame, uint32_t(size));
      frame->insert(frame->end(), data, data + size);
    }
    if (c->out_bytes + frame->size() > o_.max_client_queue) {
      // Never wait for a client: it is dropped (and may reconnect); the others go on.
      ++stats_.dropped_slow;
      spdlog::warn("tcpq hub: dropping {}: {} bytes unread (max {})", c->peer, c->out_bytes, o_.max_client_queue);
      ::close(c->fd);
      c->fd = -1;
      continue;
    }
    c->out_bytes += frame->size();
    c->out.push_back(frame);
  }
}

bool TcpqHub::flush(Client& c) {
  while (!c.out.empty()) {
    const auto& f = *c.out.front();
    const ssize_t n = ::send(c.fd, f.data() + c.out_offset, f.size() - c.out_offset, MSG_NOSIGNAL);
    if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
    c.out_offset += size_t(n);
    if (c.out_offset == f.size()) {
      c.out_bytes -= f.size();
      c.out.pop_front();
      c.out_offset = 0;
    }
  }
  return true;
}

void TcpqHub::close_client(size_t i) {
  if (clients_[i]->fd >= 0) ::close(clients_[i]->fd);
  clients_.erase(clients_.begin() + long(i));
}

void TcpqHub::run(const std::function<bool()>& stop) {
  std::vector<pollfd> fds;
  while (!stop()) {
    fds.assign(1, pollfd{listen_fd_, POLLIN, 0});
    for (auto& c : clients_) fds.push_back({c->fd, short(POLLIN | (c->out.empty() ? 0 : POLLOUT)), 0});
    const int rc = ::poll(fds.data(), fds.size(), 100);
    if (rc < 0 && errno != EINTR) throw TcpqHubError(std::string("tcpq hub: poll: ") + std::strerror(errno));
    if (rc <= 0) continue;
    const size_t polled = clients_.size();  // clients accepted below are polled next round
    if (fds[0].revents & POLLIN) accept_clients();
    for (size_t i = 0; i < polled; ++i) {
      Client& c = *clients_[i];
      const short ev = fds[i + 1].revents;
      if (c.fd < 0) continue;
      if ((ev & (POLLIN | POLLHUP | POLLERR)) && !read_from(c)) {
        ::close(c.fd);
        c.fd = -1;
      }
    }
    for (auto& c : clients_)
      if (c->fd >= 0 && !c->out.empty() && !flush(*c)) {
        ::close(c->fd);
        c->fd = -1;
      }
    for (size_t i = clients_.size(); i-- > 0;)
      if (clients_[i]->fd < 0) close_client(i);
  }
}

}  // namespace lane
