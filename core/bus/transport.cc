#include "core/bus/transport.h"

#include <lcm/lcm-cpp.hpp>

#include "core/bus/channels.h"

#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <map>
#include <optional>
#include <cstring>
#include <stdexcept>

namespace lane {

std::string default_lcm_url() {
  const char* env = std::getenv("LCM_DEFAULT_URL");
  if (env && *env) return env;
  return "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304";
}

std::string bulk_lcm_url(const std::string& url) {
  const std::string scheme = "udpm://";
  if (url.compare(0, scheme.size(), scheme) != 0) return "";
  const size_t q = url.find('?');
  const std::string addr = url.substr(scheme.size(), q == std::string::npos ? std::string::npos : q - scheme.size());
  const std::string opts = q == std::string::npos ? "" : url.substr(q);
  const size_t colon = addr.rfind(':');
  std::string host = addr.substr(0, colon);
  long port = 7667;
  if (colon != std::string::npos) {
    char* end = nullptr;
    port = std::strtol(addr.c_str() + colon + 1, &end, 10);
    if (end == addr.c_str() + colon + 1 || *end != 0 || port < 1 || port >= 65535)
      throw TransportError("bad port in LCM URL '" + url + "'");
  }
  if (host.empty()) host = "239.255.76.67";  // LCM's default group
  return scheme + host + ":" + std::to_string(port + 1) + opts;
}

namespace {

std::string url_scheme(const std::string& url) {
  const size_t p = url.find("://");
  return p == std::string::npos ? "" : url.substr(0, p);
}

// The value of `key` in the URL's query (after '?', '&'-separated), or nullopt.
std::optional<std::string> url_option(const std::string& url, const std::string& key) {
  const size_t q = url.find('?');
  if (q == std::string::npos) return std::nullopt;
  size_t b = q + 1;
  while (b <= url.size()) {
    size_t e = url.find('&', b);
    if (e == std::string::npos) e = url.size();
    const std::string kv = url.substr(b, e - b);
    const size_t eq = kv.find('=');
    if (kv.substr(0, eq) == key) return eq == std::string::npos ? "" : kv.substr(eq + 1);
    b = e + 1;
  }
  return std::nullopt;
}

}  // namespace

size_t url_size_option(const std::string& url, const std::string& key, size_t fallback) {
  auto v = url_option(url, key);
  if (!v) return fallback;
  const std::string& s = *v;
  size_t i = 0;
  uint64_t n = 0;
  while (i < s.size() && s[i] >= '0' && s[i] <= '9' && n < (uint64_t(1) << 40)) n = n * 10 + uint64_t(s[i++] - '0');
  int shift = 0;
  if (i < s.size() && (s[i] == 'k' || s[i] == 'K')) shift = 10, ++i;
  else if (i < s.size() && s[i] == 'M') shift = 20, ++i;
  else if (i < s.size() && s[i] == 'G') shift = 30, ++i;
  if (i == 0 || i != s.size() || n == 0 || n > ((uint64_t(1) << 40) >> shift))
    throw TransportError("bad " + key + " '" + s + "' in LCM URL '" + url + "' (bytes, optional k/M/G)");
  return static_cast<size_t>(n << shift);
}

std::string with_bus_limits(const std::string& url, size_t max_message, size_t max_queue) {
  const std::string scheme = url_scheme(url);
  if (scheme != "udpm" && scheme != "tcpq")
    throw TransportError("LCM URL '" + url + "': only udpm:// and tcpq:// are supported (their framing is hardened, "
                         "third_party/lcm)");
  std::string out = url;
  auto add = [&](const std::string& key, size_t value) {
    url_size_option(url, key, 0);  // validates a value the URL already has
    if (url_option(url, key)) return;
    out += (out.find('?') == std::string::npos ? "?" : "&") + key + "=" + std::to_string(value);
  };
  add("max_message_size", max_message);
  if (scheme == "udpm") add("max_queue_bytes", max_queue);
  return out;
}

namespace {

// One LCM instance, the subscriptions made on it, and the largest message it accepts.
struct LcmBus {
  LcmBus(const std::string& url, size_t default_max_message)
      : url(with_bus_limits(url, default_max_message, kMaxQueueBytes)),
        max_message(url_size_option(this->url, "max_message_size", default_max_message)),
        lcm(this->url) {
    if (!lcm.good()) throw TransportError("cannot open LCM at '" + this->url + "'");
  }
  std::string url;
  size_t max_message;
  mutable lcm::LCM lcm;  // mutable: its counts are read from const methods
  int subscriptions = 0;
  uint64_t oversize = 0;  // delivered by LCM over max_message (never, with the patched LCM)
};

class LcmTransport : public Transport {
 public:
  explicit LcmTransport(const std::string& url) : main_(url, kMainMaxMessage), bulk_url_(bulk_lcm_url(url)) {}

  int publish(const std::string& channel, const void* data, size_t size) override {
    return bus_for(channel).lcm.publish(channel, data, static_cast<unsigned int>(size));
  }

  int subscribe(const std::string& channel, RawHandler handler, int queue_capacity) override {
    LcmBus& bus = bus_for(channel);
    auto e = std::make_unique<Entry>();
    e->handler = std::move(handler);
    e->bus = &bus;
    e->sub = bus.lcm.subscribe(channel, &Entry::on_message, e.get());
    e->sub->setQueueCapacity(queue_capacity);
    ++bus.subscriptions;
    const int id = next_id_++;
    entries_.emplace(id, std::move(e));
    return id;
  }

  void unsubscribe(int id) override {
    auto it = entries_.find(id);
    if (it == entries_.end()) return;
    LcmBus* bus = it->second->bus;
    bus->lcm.unsubscribe(it->second->sub);
    entries_.erase(it);
    // The last bulk subscriber gone: close that bus so the kernel stops copying its traffic here.
    if (--bus->subscriptions == 0 && bus == bulk_.get()) {
      add(*bulk_, closed_bulk_);  // its counts outlive it
      bulk_.reset();
    }
  }

  int handle(int timeout_ms) override {
    if (!bulk_ || bulk_->subscriptions == 0) return main_.lcm.handleTimeout(timeout_ms);
    pollfd fds[2] = {{main_.lcm.getFileno(), POLLIN, 0}, {bulk_->lcm.getFileno(), POLLIN, 0}};
    int rc = ::poll(fds, 2, std::max(0, timeout_ms));
    if (rc <= 0) return rc < 0 && errno == EINTR ? 0 : rc;
    int handled = 0;
    if (fds[0].revents & POLLIN) {
      int r = main_.lcm.handleTimeout(0);
      if (r < 0) return r;
      handled += r > 0;
    }
    if (bulk_ && (fds[1].revents & POLLIN)) {
      int r = bulk_->lcm.handleTimeout(0);
      if (r < 0) return r;
      handled += r > 0;
    }
    return handled;
  }

  FramingRejects framing_rejects() const override {
    FramingRejects r = closed_bulk_;
    add(main_, r);
    if (bulk_) add(*bulk_, r);
    return r;
  }

 private:
  struct Entry {
    RawHandler handler;
    LcmBus* bus = nullptr;
    lcm::Subscription* sub = nullptr;
    void on_message(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
      // Whatever LCM delivers: a size over the bus's limit never reaches a handler.
      if (rbuf->data_size > bus->max_message) {
        ++bus->oversize;
        return;
      }
      handler(channel, static_cast<const uint8_t*>(rbuf->data), rbuf->data_size);
    }
  };

  static void add(const LcmBus& bus, FramingRejects& r) {
    lcm_recv_stats_t s{};
    lcm_get_recv_stats(bus.lcm.getUnderlyingLCM(), &s);
    r.malformed += s.malformed;
    r.oversize += s.oversize + bus.oversize;
    r.queue_full += s.queue_full;
  }

  LcmBus& bus_for(const std::string& channel) {
    if (bulk_url_.empty() || !channel::is_bulk(channel)) return main_;
    if (!bulk_) bulk_ = std::make_unique<LcmBus>(bulk_url_, kBulkMaxMessage);
    return *bulk_;
  }

  LcmBus main_;
  std::string bulk_url_;
  std::unique_ptr<LcmBus> bulk_;  // opened on first use of a bulk channel
  FramingRejects closed_bulk_;    // the counts of bulk buses closed before
  std::map<int, std::unique_ptr<Entry>> entries_;
  int next_id_ = 1;
};

}  // namespace

std::unique_ptr<Transport> make_lcm_transport(const std::string& url) {
  return std::make_unique<LcmTransport>(url);
}

MemoryTransport::MemoryTransport(std::shared_ptr<MemoryBus> bus) : bus_(std::move(bus)) {
  bus_->members.push_back(this);
}

MemoryTransport::~MemoryTransport() {
  auto& m = bus_->members;
  m.erase(std::remove(m.begin(), m.end(), this), m.end());
}

int MemoryTransport::publish(const std::string& channel, const void* data, size_t size) {
  if (bus_->drop && bus_->drop(channel)) return 0;
  for (MemoryTransport* t : bus_->members) t->deliver(channel, static_cast<const uint8_t*>(data), size);
  return 0;
}

void MemoryTransport::deliver(const std::string& channel, const uint8_t* data, size_t size) {
  for (size_t i = 0; i < subs_.size(); ++i) {
    if (!subs_[i].handler || subs_[i].channel != channel) continue;
    size_t queued = std::count_if(queue_.begin(), queue_.end(), [&](const Msg& m) { return m.sub == i; });
    if (static_cast<int>(queued) >= subs_[i].capacity) continue;  // dropped, as LCM does
    queue_.push_back(Msg{i, channel, std::vector<uint8_t>(data, data + size)});
  }
}

int MemoryTransport::subscribe(const std::string& channel, RawHandler handler, int queue_capacity) {
  subs_.push_back(Sub{channel, std::move(handler), std::max(1, queue_capacity)});
  return static_cast<int>(subs_.size());  // index + 1
}

void MemoryTransport::unsubscribe(int id) {
  if (id < 1 || static_cast<size_t>(id) > subs_.size()) return;
  const size_t i = static_cast<size_t>(id - 1);
  subs_[i].handler = nullptr;
  queue_.erase(std::remove_if(queue_.begin(), queue_.end(), [&](const Msg& m) { return m.sub == i; }), queue_.end());
}

int MemoryTransport::handle(int /*timeout_ms*/) {
  if (queue_.empty()) return 0;
  int n = 0;
  while (!queue_.empty()) {
    Msg m = std::move(queue_.front());
    queue_.pop_front();
    RawHandler h = subs_[m.sub].handler;  // a copy: the handler may unsubscribe or subscribe
    if (h) h(m.channel, m.bytes.data(), m.bytes.size());
    ++n;
  }
  return n;
}

size_t MemoryTransport::pending() const { return queue_.size(); }

}  // namespace lane
