// Byte transport behind LCM (Drake's DrakeLcmInterface pattern): the real LCM bus and an
// in-memory bus, so services can be unit-tested in one process. Not thread-safe: one thread
// publishes and calls handle(). Handlers run inside handle().
//
// Bulk channels (channel::is_bulk: replay batches, megabytes per learner update) travel on a
// second LCM bus, bulk_lcm_url(url), so that only the processes subscribed to them receive
// them: on UDP multicast every member of a group receives every datagram, and filtering by
// channel only happens after the kernel has copied it into each process (docs/DECISIONS.md).
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace lane {

using RawHandler = std::function<void(const std::string& channel, const uint8_t* data, size_t size)>;

class Transport {
 public:
  virtual ~Transport() = default;
  // Returns 0 on success, non-zero when the message could not be sent.
  virtual int publish(const std::string& channel, const void* data, size_t size) = 0;
  // `channel` is an exact name (LCM regexes are allowed on the LCM transport). queue_capacity
  // bounds the messages waiting for handle(); the excess is dropped by the transport. Returns
  // an id for unsubscribe().
  virtual int subscribe(const std::string& channel, RawHandler handler, int queue_capacity) = 0;
  // The handler is never called again (unknown ids are ignored). Not from inside a handler
  // (closing the bulk bus while it dispatches).
  virtual void unsubscribe(int id) = 0;
  // Waits up to timeout_ms for messages and dispatches them. Returns >0 when at least one
  // message was handled, 0 on timeout, <0 on error. Never spins.
  virtual int handle(int timeout_ms) = 0;

  // What arrived below the envelope and was refused before any handler saw it (the patched
  // LCM's counts, third_party/lcm, plus the transport's own size check), totals since start.
  struct FramingRejects {
    uint64_t malformed = 0;   // bad framing: lengths, offsets, fragment numbers, channel names
    uint64_t oversize = 0;    // over the bus's max_message_size
    uint64_t queue_full = 0;  // complete messages dropped at the bus's max_queue_bytes
  };
  virtual FramingRejects framing_rejects() const { return {}; }
};

// The default URL: loopback-friendly multicast, ttl 0, a 4 MB receive buffer (CONVENTIONS.md).
std::string default_lcm_url();
// The URL to use: `flag` (--lcm-url) when given, else $LCM_DEFAULT_URL, else the default.
inline std::string lcm_url(const std::string& flag) { return flag.empty() ? default_lcm_url() : flag; }

// Memory a peer can make a receiver hold before any MAC is checked, per bus (URL options of the
// patched LCM, docs/SECURITY.md): the largest message accepted and the bytes of complete
// messages waiting for handle(). The defaults cover the largest message the system sends on
// that bus (measured in docs/SECURITY.md "Resource limits"); a URL's own options win.
inline constexpr size_t kMainMaxMessage = size_t(2) << 20;   // a 512-px two-camera transition
inline constexpr size_t kBulkMaxMessage = size_t(128) << 10; // one batch chunk (chunking.h)
inline constexpr size_t kMaxQueueBytes = size_t(64) << 20;
// `url` with max_message_size and max_queue_bytes added where it names none (udpm: both;
// tcpq: max_message_size). Throws TransportError for a provider the project does not use
// (only udpm and tcpq are hardened) and for an option that is not a size.
std::string with_bus_limits(const std::string& url, size_t max_message, size_t max_queue);
// The value of a size option (bytes; suffix k, M or G as the patched LCM reads it) in `url`,
// or `fallback` when absent. Throws TransportError when present but not a size.
size_t url_size_option(const std::string& url, const std::string& key, size_t fallback);

// The bus of the bulk channels for a main bus `url`: the next port of a udpm:// URL (LCM's
// default port 7667 when none is given), same address and options; "" (= the main bus itself)
// for any other provider.
std::string bulk_lcm_url(const std::string& url);
// Real LCM on `url` (bulk channels on bulk_lcm_url(url), opened on first use). Throws
// TransportError when LCM cannot be initialised.
std::unique_ptr<Transport> make_lcm_transport(const std::string& url);

// In-process bus: publish() queues to every matching subscriber of every MemoryTransport that
// shares the same MemoryBus; handle() delivers them. Optional drop hook simulates loss.
class MemoryBus;
class MemoryTransport : public Transport {
 public:
  explicit MemoryTransport(std::shared_ptr<MemoryBus> bus);
  ~MemoryTransport() override;
  int publish(const std::string& channel, const void* data, size_t size) override;
  int subscribe(const std::string& channel, RawHandler handler, int queue_capacity) override;
  void unsubscribe(int id) override;
  int handle(int timeout_ms) override;
  size_t pending() const;

  struct Sub {
    std::string channel;
    RawHandler handler;  // empty once unsubscribed
    int capacity;
  };
  struct Msg {
    size_t sub;
    std::string channel;
    std::vector<uint8_t> bytes;
  };
  void deliver(const std::string& channel, const uint8_t* data, size_t size);

 private:
  std::shared_ptr<MemoryBus> bus_;
  std::vector<Sub> subs_;
  std::deque<Msg> queue_;
};

class MemoryBus {
 public:
  // Returns true to drop the message (test hook for loss).
  std::function<bool(const std::string& channel)> drop;
  std::vector<MemoryTransport*> members;
};

struct TransportError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace lane
