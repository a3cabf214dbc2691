// Periodic LANE_HEARTBEAT and LANE_STATS publisher for a service. tick() is cheap; call it in
// every loop iteration. With every heartbeat, once the Node or the transport refused anything, it
// also publishes LANE_STATS `rejected_<channel>` per channel, `rejected_<reason>` per reason
// (undecodable, unsigned, bad_mac, replayed, stale: core/bus/node.h) and what was refused below
// the envelope: `rejected_framing`, `rejected_oversize`, `dropped_queue_bytes` (transport.h).
// Not thread-safe (uses the service's Node).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/bus/node.h"

namespace lane {

class Heartbeat {
 public:
  Heartbeat(Node& node, std::string role, double period_s = 1.0);
  void set_state(const std::string& s) { state_ = s; }
  void set_detail(const std::string& d) { detail_ = d; }
  // Publishes when a period elapsed (or force). Returns true when it published.
  bool tick(bool force = false);

 private:
  Node& node_;
  std::string role_;
  double period_s_;
  double start_s_;
  double last_s_ = -1e9;
  std::string state_ = "starting";
  std::string detail_;
};

void publish_stats(Node& node, const std::string& role,
                   const std::vector<std::pair<std::string, double>>& values);

// A LANE_STATS value read as a count: false (and *out untouched) unless it is finite and in
// [0, 2^62]. Received values may be hostile; a cast of NaN or 1e300 to an integer is undefined.
bool stat_count(double v, int64_t* out);

}  // namespace lane
