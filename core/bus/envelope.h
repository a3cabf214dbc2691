// The bytes every Node puts on the bus: the LCM encoding of a message followed by a 52-byte
// trailer, [epoch: u64 little-endian][nonce: 24 bytes][mac: 16 bytes][magic: "LNS2" signed |
// "LNU2" unsigned; nonce and mac zero]. The MAC (mac.h) covers the channel name, a zero byte,
// the whole LCM encoding (header: sender, seq, utime; and every field) and the epoch, under the
// one-time key of the nonce (random per message). The epoch is random per Node (per process
// start), so a restarted sender starts a stream that no one without the key can extend.
//
// ReplayGuard keeps the highest seq of every (subscription, sender, epoch) and refuses a
// message whose seq is not higher (replayed or repeated), and a message of a stream it has not
// seen that is stamped more than max_skew before this process started (a capture from before
// it ran). A subscription opened late starts with the highest seqs this process has seen on its
// channel since it started, so a message captured earlier in the process's life cannot be
// played into it. Not thread-safe.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "core/bus/mac.h"

namespace lane {

inline constexpr size_t kTrailerBytes = 8 + kNonceBytes + kMacBytes + 4;

// Appends the trailer to `buf`, which holds the LCM encoding. Unsigned (zero MAC) without key.
void seal_envelope(const std::string& channel, std::vector<uint8_t>& buf, uint64_t epoch, const MacKey* key);

enum class EnvelopeVerdict { kOk, kMalformed, kUnsigned, kBadMac };
struct OpenedEnvelope {
  EnvelopeVerdict verdict;
  size_t body_size;  // bytes of the LCM encoding
  uint64_t epoch;
};
// With a key, the MAC must verify (unsigned messages are refused); without one, signed and
// unsigned messages are both accepted (nothing to verify with).
OpenedEnvelope open_envelope(const std::string& channel, const uint8_t* data, size_t size, const MacKey* key);

class ReplayGuard {
 public:
  enum class Verdict { kFresh, kReplayed, kStale };
  ReplayGuard(int64_t start_us, int64_t max_skew_us, size_t capacity = 4096)
      : start_us_(start_us), max_skew_us_(max_skew_us), capacity_(capacity) {}
  // A new subscription on `channel`: it inherits the channel's streams seen so far.
  void open(int subscription, const std::string& channel);
  // Records seq as the stream's highest when fresh.
  Verdict check(int subscription, const std::string& channel, const std::string& sender, uint64_t epoch, int64_t seq,
                int64_t utime_us);
  size_t streams() const { return streams_.size(); }

 private:
  struct Stream {
    int64_t seq;
    uint64_t used;
  };
  int64_t start_us_, max_skew_us_;
  size_t capacity_;
  uint64_t clock_ = 0;
  std::map<std::tuple<int, std::string, uint64_t>, Stream> streams_;
  std::map<std::tuple<std::string, std::string, uint64_t>, int64_t> by_channel_;  // highest seq per channel stream
};

}  // namespace lane
