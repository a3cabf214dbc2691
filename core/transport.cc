#include "core/transport.h"

#include <lcm/lcm-cpp.hpp>

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace lane {

std::string default_lcm_url() {
  const char* env = std::getenv("LCM_DEFAULT_URL");
  if (env && *env) return env;
  return "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304";
}

namespace {

class LcmTransport : public Transport {
 public:
  explicit LcmTransport(const std::string& url) : lcm_(url) {
    if (!lcm_.good()) throw TransportError("cannot open LCM at '" + url + "'");
  }
  int publish(const std::string& channel, const void* data, size_t size) override {
    return lcm_.publish(channel, data, static_cast<unsigned int>(size));
  }
  void subscribe(const std::string& channel, RawHandler handler, int queue_capacity) override {
    handlers_.push_back(std::make_unique<Entry>(Entry{std::move(handler)}));
    lcm::Subscription* s =
        lcm_.subscribe(channel, &Entry::on_message, handlers_.back().get());
    s->setQueueCapacity(queue_capacity);
  }
  int handle(int timeout_ms) override { return lcm_.handleTimeout(timeout_ms); }

 private:
  struct Entry {
    RawHandler handler;
    void on_message(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
      handler(channel, static_cast<const uint8_t*>(rbuf->data), rbuf->data_size);
    }
  };
  lcm::LCM lcm_;
  std::vector<std::unique_ptr<Entry>> handlers_;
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
    if (subs_[i].channel != channel) continue;
    size_t queued = std::count_if(queue_.begin(), queue_.end(), [&](const Msg& m) { return m.sub == i; });
    if (static_cast<int>(queued) >= subs_[i].capacity) continue;  // dropped, as LCM does
    queue_.push_back(Msg{i, channel, std::vector<uint8_t>(data, data + size)});
  }
}

void MemoryTransport::subscribe(const std::string& channel, RawHandler handler, int queue_capacity) {
  subs_.push_back(Sub{channel, std::move(handler), std::max(1, queue_capacity)});
}

int MemoryTransport::handle(int /*timeout_ms*/) {
  if (queue_.empty()) return 0;
  int n = 0;
  while (!queue_.empty()) {
    Msg m = std::move(queue_.front());
    queue_.pop_front();
    subs_[m.sub].handler(m.channel, m.bytes.data(), m.bytes.size());
    ++n;
  }
  return n;
}

size_t MemoryTransport::pending() const { return queue_.size(); }

}  // namespace lane
