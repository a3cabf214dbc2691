// Typed LCM node: publish<T> fills T::header (utime, sender, seq); subscribe<T> decodes and
// counts undecodable messages instead of crashing; exceptions thrown by a handler are caught
// inside the transport callback and rethrown from spin_once(), never through LCM's C code.
// Not thread-safe; one thread owns a Node.
#pragma once

#include <cstdint>
#include <exception>
#include <functional>
#include <map>
#include <memory>
#include <string>

#include "core/clock.h"
#include "core/transport.h"

namespace lane {

class Node {
 public:
  Node(Transport& transport, std::string sender) : t_(transport), sender_(std::move(sender)) {}

  const std::string& sender() const { return sender_; }
  Transport& transport() { return t_; }

  template <class T>
  int publish(const std::string& channel, T& msg) {
    return publish_with(channel, msg, [](T&) {});
  }

  // As publish, with `finish(msg)` called after the header is filled and before encoding (for a
  // MAC that covers the header).
  template <class T, class F>
  int publish_with(const std::string& channel, T& msg, F&& finish) {
    msg.header.utime = now_us();
    msg.header.sender = sender_;
    msg.header.seq = seq_++;
    finish(msg);
    int n = msg.getEncodedSize();
    if (n < 0) return -1;
    buf_.resize(static_cast<size_t>(n));
    if (msg.encode(buf_.data(), 0, n) != n) return -1;
    int rc = t_.publish(channel, buf_.data(), buf_.size());
    if (rc != 0) ++publish_errors_;
    return rc;
  }

  // Returns the id for unsubscribe().
  template <class T>
  int subscribe(const std::string& channel, std::function<void(const T&)> handler, int queue_capacity) {
    return t_.subscribe(
        channel,
        [this, handler = std::move(handler)](const std::string& ch, const uint8_t* data, size_t size) {
          if (pending_error_) return;
          T msg;
          int rc = -1;
          try {  // the decoders are bounded (lcmtypes/harden_decoders.cmake); this is the backstop
            rc = size > size_t(INT32_MAX) ? -1 : msg.decode(data, 0, static_cast<int>(size));
          } catch (...) {
            rc = -1;
          }
          if (rc < 0) {
            ++decode_errors_[ch];
            return;
          }
          try {
            handler(msg);
          } catch (...) {
            pending_error_ = std::current_exception();
          }
        },
        queue_capacity);
  }

  void unsubscribe(int id) { t_.unsubscribe(id); }

  // Waits up to timeout_ms; returns what Transport::handle returns. Rethrows a handler's
  // exception here, outside the callback.
  int spin_once(int timeout_ms) {
    int rc = t_.handle(timeout_ms);
    if (pending_error_) {
      auto e = pending_error_;
      pending_error_ = nullptr;
      std::rethrow_exception(e);
    }
    return rc;
  }

  uint64_t decode_errors() const {
    uint64_t s = 0;
    for (auto& [k, v] : decode_errors_) s += v;
    return s;
  }
  uint64_t decode_errors(const std::string& channel) const {
    auto it = decode_errors_.find(channel);
    return it == decode_errors_.end() ? 0 : it->second;
  }
  // Received messages that did not decode, per channel (heartbeat.h publishes them as
  // `rejected_<channel>` in LANE_STATS).
  const std::map<std::string, uint64_t>& decode_error_counts() const { return decode_errors_; }
  uint64_t publish_errors() const { return publish_errors_; }

 private:
  Transport& t_;
  std::string sender_;
  int64_t seq_ = 0;
  std::vector<uint8_t> buf_;
  std::map<std::string, uint64_t> decode_errors_;
  uint64_t publish_errors_ = 0;
  std::exception_ptr pending_error_;
};

}  // namespace lane
