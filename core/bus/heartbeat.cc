#include "core/bus/heartbeat.h"

#include <unistd.h>

#include <cmath>

#include "core/bus/channels.h"
#include "core/clock.h"
#include "lane/heartbeat_t.hpp"
#include "lane/stats_t.hpp"

namespace lane {

Heartbeat::Heartbeat(Node& node, std::string role, double period_s)
    : node_(node), role_(std::move(role)), period_s_(period_s), start_s_(mono_s()) {}

bool Heartbeat::tick(bool force) {
  double now = mono_s();
  if (!force && now - last_s_ < period_s_) return false;
  last_s_ = now;
  heartbeat_t hb;
  hb.role = role_;
  hb.pid = static_cast<int32_t>(getpid());
  hb.state = state_;
  hb.uptime_s = now - start_s_;
  hb.detail = detail_;
  node_.publish(channel::kHeartbeat, hb);
  // Received messages this process refused, per channel and per reason, and datagrams refused
  // below the envelope (framing, size, queue bytes), once any were.
  const auto& rejected = node_.rejected_by_channel();
  const Transport::FramingRejects f = node_.transport().framing_rejects();
  if (!rejected.empty() || f.malformed + f.oversize + f.queue_full > 0) {
    std::vector<std::pair<std::string, double>> v;
    for (auto& [ch, n] : rejected) v.emplace_back("rejected_" + ch, double(n));
    for (Reject r : kRejectReasons)
      v.emplace_back(std::string("rejected_") + reject_name(r), double(node_.rejected(r)));
    v.emplace_back("rejected_framing", double(f.malformed));
    v.emplace_back("rejected_oversize", double(f.oversize));
    v.emplace_back("dropped_queue_bytes", double(f.queue_full));
    publish_stats(node_, role_, v);
  }
  return true;
}

bool stat_count(double v, int64_t* out) {
  if (!std::isfinite(v) || v < 0 || v > 4.611686018427388e18) return false;
  *out = static_cast<int64_t>(v);
  return true;
}

void publish_stats(Node& node, const std::string& role,
                   const std::vector<std::pair<std::string, double>>& values) {
  stats_t s;
  s.role = role;
  s.n = static_cast<int32_t>(values.size());
  for (auto& [k, v] : values) {
    s.names.push_back(k);
    s.values.push_back(v);
  }
  node.publish(channel::kStats, s);
}

}  // namespace lane
