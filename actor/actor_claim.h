// Before an actor publishes anything it claims its id on the bus: it listens for `listen_s`
// (and until the replay's first LANE_ACK) and is refused when another live process already
// sends heartbeats as actor-<id>. Its record epoch is then the newest epoch the replay holds for
// the id, plus one: a counter kept durably by the replay, never the wall clock, so a clock step
// backwards cannot make a restarted actor's records stale. Borrows the Node; single-threaded.
#pragma once

#include <cstdint>
#include <functional>
#include <stdexcept>
#include <string>

#include "core/bus/node.h"
#include "lane/ack_t.hpp"
#include "lane/heartbeat_t.hpp"

namespace lane {

struct ActorIdInUse : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The newest epoch `ack` lists for `actor_id`, or 0.
int64_t newest_epoch_in_ack(const ack_t& ack, int32_t actor_id);

// Returns this process's record epoch (>= 1). Throws ActorIdInUse when a heartbeat of
// actor-<id> from another process, stamped no more than kClaimSkewS before the claim began,
// arrives while listening (older ones are a dead process's, re-sent: docs/SECURITY.md); gives up
// (std::runtime_error) when no LANE_ACK came within wait_s. `stop()` aborts the wait (returns 0).
inline constexpr double kClaimSkewS = 2.0;
int64_t claim_actor_id(Node& node, int32_t actor_id, double listen_s, double wait_s, const std::function<bool()>& stop);

// A heartbeat of another process under this actor's name: true when this process is the one
// to yield, i.e. the other has been up longer (the older actor keeps the id).
bool should_yield_id(const heartbeat_t& other, double my_uptime_s);

}  // namespace lane
