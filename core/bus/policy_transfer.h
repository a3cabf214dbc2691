// LANE_POLICY transfer: the learner's PolicyPublisher splits a versioned policy payload into
// policy_chunk_t chunks; an actor's PolicyReceiver reassembles them and keeps only versions newer
// than the last accepted one. Every chunk, its version included, is authenticated and checked
// for replay by the Node (core/bus/envelope.h), so a forged chunk never reaches the reassembler and a
// captured one is refused. Both borrow a Node; not thread-safe.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <vector>

#include "core/bus/chunking.h"
#include "core/bus/node.h"
#include "lane/policy_chunk_t.hpp"

namespace lane {


class PolicyPublisher {
 public:
  explicit PolicyPublisher(Node& node, size_t chunk_size = kDefaultChunkSize)
      : node_(node), chunk_size_(chunk_size) {}
  // Publishes every chunk of one version; returns the number of chunks (publish errors are
  // counted by the Node).
  int publish(int64_t version, const std::vector<uint8_t>& payload);

 private:
  Node& node_;
  size_t chunk_size_;
  int64_t next_payload_id_ = 0;
};

struct PolicyReceiverStats {
  uint64_t chunks = 0, completed = 0, accepted = 0;
  uint64_t stale = 0;      // version not newer than the last accepted
  uint64_t rejected = 0;   // inconsistent chunks
};

class PolicyReceiver {
 public:
  // Subscribes to LANE_POLICY.
  explicit PolicyReceiver(Node& node);
  // The newest complete payload that arrived since the last call (version, bytes), if any.
  std::optional<std::pair<int64_t, std::vector<uint8_t>>> take();
  int64_t version() const { return accepted_version_; }
  const PolicyReceiverStats& stats() const { return stats_; }

 private:
  void on_chunk(const policy_chunk_t& c);
  Reassembler reasm_;
  std::map<int64_t, int64_t> versions_;  // payload id -> version, of the payloads in reassembly
  int64_t accepted_version_ = -1;
  std::optional<std::pair<int64_t, std::vector<uint8_t>>> latest_;
  PolicyReceiverStats stats_;
};

}  // namespace lane
