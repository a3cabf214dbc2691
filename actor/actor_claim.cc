#include "actor/actor_claim.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>

#include "core/bus/channels.h"
#include "core/clock.h"

namespace lane {

int64_t newest_epoch_in_ack(const ack_t& ack, int32_t actor_id) {
  int64_t newest = 0;
  const size_t n = std::min({size_t(std::max(0, ack.n)), ack.actor_id.size(), ack.actor_epoch.size()});
  for (size_t i = 0; i < n; ++i)
    if (ack.actor_id[i] == actor_id) newest = std::max(newest, ack.actor_epoch[i]);
  return newest;
}

bool should_yield_id(const heartbeat_t& other, double my_uptime_s) {
  return std::isfinite(other.uptime_s) && other.uptime_s >= my_uptime_s;
}

int64_t claim_actor_id(Node& node, int32_t actor_id, double listen_s, double wait_s, const std::function<bool()>& stop) {
  const std::string me = "actor-" + std::to_string(actor_id);
  bool acked = false;
  int64_t newest = 0;
  std::string in_use;
  // A live twin stamps its heartbeats now; one stamped before this claim began (beyond the hosts'
  // clock skew) is a dead process's, captured and re-sent, and must not stop its replacement. A
  // live twin on a host whose clock is further behind is still found later (should_yield_id).
  const int64_t since_us = now_us() - static_cast<int64_t>(kClaimSkewS * 1e6);
  int hb = node.subscribe<heartbeat_t>(
      channel::kHeartbeat,
      [&](const heartbeat_t& h) {
        if (h.header.sender == me && node.handled_epoch() != node.epoch() && h.header.utime >= since_us &&
            in_use.empty())
          in_use = me + " (pid " + std::to_string(h.pid) + ", state " + h.state + ")";
      },
      channel::kSmallQueue);
  int ak = node.subscribe<ack_t>(
      channel::kAck,
      [&](const ack_t& a) {
        acked = true;
        newest = std::max(newest, newest_epoch_in_ack(a, actor_id));
      },
      channel::kSmallQueue);
  const double t0 = mono_s();
  double next_note = t0 + 10;
  while (!stop() && in_use.empty() && (!acked || mono_s() - t0 < listen_s)) {
    node.spin_once(50);
    const double now = mono_s();
    if (!acked && now - t0 > wait_s) break;
    if (!acked && now >= next_note) {
      spdlog::info("waiting for the replay's LANE_ACK to choose this actor's epoch ({:.0f} s)", now - t0);
      next_note += 10;
    }
  }
  node.unsubscribe(hb);
  node.unsubscribe(ak);
  if (!in_use.empty())
    throw ActorIdInUse("actor id " + std::to_string(actor_id) + " is in use: a live " + in_use +
                       " sends heartbeats; stop it, or start this actor with another --id");
  if (stop()) return 0;
  if (!acked)
    throw std::runtime_error("no LANE_ACK from the replay in " + std::to_string(int(wait_s)) +
                             " s: is lane-replay running on this bus (--lcm-url, and the same key)?");
  return newest + 1;
}

}  // namespace lane
