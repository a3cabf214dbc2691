// lane-replay's LCM front: LANE_TRANSITION -> ReplayStore (commit, then LANE_ACK), LANE_BATCH_REQ
// -> chunked LANE_BATCH (re-sends missing chunks from a per-client cache), or into the client's
// shared-memory slot when the request names one this host has (core/bus/shm_slots.h), LANE_BONUS and
// LANE_PRIORITY -> store, LANE_STATS / LANE_HEARTBEAT. Borrows node and store; single thread.
#pragma once

#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "core/bus/batch_codec.h"
#include "core/bus/chunking.h"
#include "core/bus/heartbeat.h"
#include "core/bus/node.h"
#include "core/bus/shm_slots.h"
#include "lane/batch_request_t.hpp"
#include "replay/replay_store.h"

namespace lane::replay {

struct ServiceCounters {
  uint64_t batches_served = 0, chunks_sent = 0, chunks_resent = 0, bad_requests = 0, acks_sent = 0;
  uint64_t batches_shm = 0;  // of batches_served: written into the client's shared-memory slot
  uint64_t shm_refused = 0;  // segments a request named that could not be mapped (answered over the bus)
};

class ReplayService {
 public:
  ReplayService(Node& node, ReplayStore& store);
  ~ReplayService();  // unsubscribes: the Node outlives a service closed by a storage outage

  // One loop iteration: waits up to timeout_ms for messages, drains the queue, commits when due
  // (then acks), serves at most one batch request, publishes periodic acks/stats/heartbeat.
  void step(int timeout_ms);
  // Loops until stop() is true; commits what is queued before returning.
  void run(const std::function<bool()>& stop);
  void publish_acks();
  std::vector<std::pair<std::string, double>> stats() const;
  const ServiceCounters& counters() const { return c_; }

 private:
  void serve(const batch_request_t& q);
  void send_chunks(const std::string& client, int64_t id, const std::vector<uint8_t>& payload,
                   const std::vector<int>& which);
  // The client's segment the request names, mapped (nullptr when none, or it cannot be).
  ShmSlots* segment_for(const batch_request_t& q);
  void send_shm_notice(const batch_request_t& q, size_t size);
  Node& node_;
  ReplayStore& store_;
  std::vector<int> subscriptions_;
  Heartbeat hb_;
  std::deque<batch_request_t> requests_;
  std::map<std::string, SentPayloads> sent_;  // per client
  std::map<std::string, ShmSlots> shm_;       // per client: its segment, mapped
  std::map<std::string, std::string> shm_refused_;  // per client: the last name that could not be
  Batch batch_;                  // reused from batch to batch (its buffers stay allocated)
  std::vector<uint8_t> spare_;   // an evicted payload's buffer, encoded into next
  ServiceCounters c_;
  double last_ack_s_ = 0, last_stats_s_ = 0, start_s_;
  std::string last_bad_request_;  // why the last bad request was refused (its log line)
  double last_bad_log_s_ = -1e9, last_shm_log_s_ = -1e9;
};

}  // namespace lane::replay
