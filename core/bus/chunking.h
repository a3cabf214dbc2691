// Chunked transfer of large payloads (batches, policy weights) over a datagram bus.
// The sender splits a payload into chunks of at most `chunk_size` bytes (well under the socket
// buffer) and keeps recent payloads to re-send chunks a receiver reports missing; the receiver
// reassembles by payload id and lists what is missing. Not thread-safe.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <utility>
#include <vector>

namespace lane {

inline constexpr size_t kDefaultChunkSize = 60000;  // one UDP datagram of LCM, no fragmentation

// [begin, end) byte ranges of the chunks of a payload of `total` bytes; at least one chunk.
std::vector<std::pair<size_t, size_t>> chunk_ranges(size_t total, size_t chunk_size);

class Reassembler {
 public:
  enum class Result { kIncomplete, kComplete, kDuplicate, kRejected };

  // Limits on what a (possibly hostile) sender can make this receiver hold: bytes of one
  // payload, chunks of one payload, payloads open at once (the oldest is dropped for a new one).
  explicit Reassembler(size_t max_total_bytes = size_t(1) << 30, size_t max_open = 64, size_t max_chunks = 65536)
      : max_total_(max_total_bytes), max_open_(max_open), max_chunks_(max_chunks) {}

  // Adds one chunk; kRejected when index/count/total are inconsistent with earlier chunks of
  // the same id or out of bounds. `now_s` is any monotonic clock in seconds.
  Result add(int64_t id, int index, int count, int64_t total, const uint8_t* data, size_t size,
             double now_s);
  // Moves out a complete payload (empty when id is not complete) and forgets it.
  std::vector<uint8_t> take(int64_t id);
  bool complete(int64_t id) const;
  std::vector<int> missing(int64_t id) const;
  // Incomplete payloads that received no chunk for `timeout_s`.
  std::vector<int64_t> stale(double now_s, double timeout_s) const;
  void drop(int64_t id) { open_.erase(id); }
  size_t open() const { return open_.size(); }

 private:
  struct Partial {
    int count = 0;
    int64_t total = 0;
    int received = 0;
    int64_t bytes = 0;
    double last_s = 0;
    std::vector<std::vector<uint8_t>> chunks;
    std::vector<bool> have;
  };
  size_t max_total_;
  size_t max_open_;
  size_t max_chunks_;
  std::map<int64_t, Partial> open_;
};

// Sender-side memory of the last `capacity` payloads, for re-sending missing chunks.
class SentPayloads {
 public:
  explicit SentPayloads(size_t capacity = 8) : capacity_(capacity) {}
  // Returns the buffer of an evicted payload (empty when none), for reuse.
  std::vector<uint8_t> put(int64_t id, std::vector<uint8_t> bytes);
  const std::vector<uint8_t>* get(int64_t id) const;

 private:
  size_t capacity_;
  std::map<int64_t, std::vector<uint8_t>> by_id_;
};

}  // namespace lane
