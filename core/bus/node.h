// Typed LCM node: publish<T> fills T::header (utime, sender, seq) and seals the encoding in an
// envelope (envelope.h: the process's random epoch and, with a key, a MAC over everything);
// subscribe<T> opens the envelope, decodes, and refuses replayed and stale messages; what it
// refuses is counted per channel and per reason instead of crashing anything. Exceptions thrown
// by a handler are caught inside the transport callback and rethrown from spin_once(), never
// through LCM's C code. Not thread-safe; one thread owns a Node.
#pragma once

#include <cstdint>
#include <exception>
#include <functional>
#include <iterator>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/clock.h"
#include "core/bus/envelope.h"
#include "core/bus/mac.h"
#include "core/bus/transport.h"

namespace lane {

// Why a received message was refused (totals published as rejected_<reason> in LANE_STATS).
enum class Reject { kUndecodable, kUnsigned, kBadMac, kReplayed, kStale };
inline constexpr Reject kRejectReasons[] = {Reject::kUndecodable, Reject::kUnsigned, Reject::kBadMac,
                                            Reject::kReplayed, Reject::kStale};
const char* reject_name(Reject r);
// A random 64-bit epoch (never 0), from the OS's random source.
uint64_t random_epoch();

class Node {
 public:
  // With a key every message is signed and every received one must verify. max_skew_s: how
  // long before this Node's start a message of an unseen stream may be stamped.
  Node(Transport& transport, std::string sender, std::optional<MacKey> key = std::nullopt, double max_skew_s = 10.0)
      : t_(transport),
        sender_(std::move(sender)),
        key_(std::move(key)),
        epoch_(random_epoch()),
        guard_(now_us(), static_cast<int64_t>(max_skew_s * 1e6)) {}

  const std::string& sender() const { return sender_; }
  Transport& transport() { return t_; }
  bool signing() const { return key_.has_value(); }
  // This process's stream epoch, and (inside a handler) the epoch of the message being handled.
  uint64_t epoch() const { return epoch_; }
  uint64_t handled_epoch() const { return handled_epoch_; }

  template <class T>
  int publish(const std::string& channel, T& msg) {
    msg.header.utime = now_us();
    msg.header.sender = sender_;
    msg.header.seq = seq_++;
    int n = msg.getEncodedSize();
    if (n < 0) return -1;
    buf_.resize(static_cast<size_t>(n));
    if (msg.encode(buf_.data(), 0, n) != n) return -1;
    seal_envelope(channel, buf_, epoch_, key_ ? &*key_ : nullptr);
    int rc = t_.publish(channel, buf_.data(), buf_.size());
    if (rc != 0) ++publish_errors_;
    return rc;
  }

  // Returns the id for unsubscribe().
  template <class T>
  int subscribe(const std::string& channel, std::function<void(const T&)> handler, int queue_capacity) {
    const int stream_key = next_subscription_++;
    guard_.open(stream_key, channel);
    return t_.subscribe(
        channel,
        [this, stream_key, handler = std::move(handler)](const std::string& ch, const uint8_t* data, size_t size) {
          if (pending_error_) return;
          OpenedEnvelope env = open_envelope(ch, data, size, key_ ? &*key_ : nullptr);
          if (env.verdict != EnvelopeVerdict::kOk) {
            refuse(ch, env.verdict == EnvelopeVerdict::kMalformed ? Reject::kUndecodable
                       : env.verdict == EnvelopeVerdict::kUnsigned ? Reject::kUnsigned
                                                                   : Reject::kBadMac);
            return;
          }
          T msg;
          int rc = -1;
          try {  // the decoders are bounded (lcmtypes/harden_decoders.cmake); this is the backstop
            rc = env.body_size > size_t(INT32_MAX) ? -1 : msg.decode(data, 0, static_cast<int>(env.body_size));
          } catch (...) {
            rc = -1;
          }
          if (rc < 0) return refuse(ch, Reject::kUndecodable);
          auto v = guard_.check(stream_key, ch, msg.header.sender, env.epoch, msg.header.seq, msg.header.utime);
          if (v != ReplayGuard::Verdict::kFresh)
            return refuse(ch, v == ReplayGuard::Verdict::kReplayed ? Reject::kReplayed : Reject::kStale);
          handled_epoch_ = env.epoch;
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

  // Received messages refused, in all, per channel (heartbeat.h publishes them as
  // `rejected_<channel>`), and per reason.
  uint64_t rejected() const;
  uint64_t rejected(const std::string& channel) const;
  uint64_t rejected(Reject reason) const;
  const std::map<std::string, uint64_t>& rejected_by_channel() const { return rejected_; }
  uint64_t publish_errors() const { return publish_errors_; }

 private:
  void refuse(const std::string& channel, Reject why) {
    ++rejected_[channel];
    ++reasons_[static_cast<size_t>(why)];
  }

  Transport& t_;
  std::string sender_;
  std::optional<MacKey> key_;
  uint64_t epoch_;
  uint64_t handled_epoch_ = 0;
  ReplayGuard guard_;
  int next_subscription_ = 0;
  int64_t seq_ = 0;
  std::vector<uint8_t> buf_;
  std::map<std::string, uint64_t> rejected_;
  uint64_t reasons_[std::size(kRejectReasons)] = {};
  uint64_t publish_errors_ = 0;
  std::exception_ptr pending_error_;
};

}  // namespace lane
