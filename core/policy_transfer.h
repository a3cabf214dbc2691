// LANE_POLICY transfer: the learner's PolicyPublisher splits a versioned policy payload into
// policy_chunk_t chunks, each carrying the MAC of the whole payload when a key is set; an actor's
// PolicyReceiver reassembles, verifies and keeps only versions newer than the last accepted one.
// The MAC covers the whole reassembled payload (the version travels in the clear; a replayed old
// payload can at most re-install weights the learner once signed). Both borrow a Node; not
// thread-safe.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <vector>

#include "core/chunking.h"
#include "core/mac.h"
#include "core/node.h"
#include "lane/policy_chunk_t.hpp"

namespace lane {


class PolicyPublisher {
 public:
  PolicyPublisher(Node& node, std::optional<MacKey> key, size_t chunk_size = kDefaultChunkSize)
      : node_(node), key_(std::move(key)), chunk_size_(chunk_size) {}
  // Publishes every chunk of one version; returns the number of chunks (publish errors are
  // counted by the Node).
  int publish(int64_t version, const std::vector<uint8_t>& payload);
  bool signing() const { return key_.has_value(); }

 private:
  Node& node_;
  std::optional<MacKey> key_;
  size_t chunk_size_;
  int64_t next_payload_id_ = 0;
};

struct PolicyReceiverStats {
  uint64_t chunks = 0, completed = 0, accepted = 0;
  uint64_t bad_mac = 0;    // unsigned while a key is set, or MAC mismatch
  uint64_t stale = 0;      // version not newer than the last accepted
  uint64_t rejected = 0;   // inconsistent chunks
};

class PolicyReceiver {
 public:
  // Subscribes to LANE_POLICY. With a key, unsigned or wrongly signed payloads are refused.
  PolicyReceiver(Node& node, std::optional<MacKey> key);
  // The newest verified payload that arrived since the last call (version, bytes), if any.
  std::optional<std::pair<int64_t, std::vector<uint8_t>>> take();
  int64_t version() const { return accepted_version_; }
  const PolicyReceiverStats& stats() const { return stats_; }

 private:
  void on_chunk(const policy_chunk_t& c);
  std::optional<MacKey> key_;
  Reassembler reasm_;
  std::map<int64_t, std::pair<int64_t, std::vector<uint8_t>>> macs_;  // payload id -> (version, mac)
  int64_t accepted_version_ = -1;
  std::optional<std::pair<int64_t, std::vector<uint8_t>>> latest_;
  PolicyReceiverStats stats_;
};

}  // namespace lane
