// A store that cannot take writes (disk full, a read-only file or directory, an I/O error) is
// an outage, not a crash: lane-replay closes the store, acks nothing (the actors keep their
// records in their outboxes and pause when those fill), says why once, keeps its heartbeat
// (state "storage_unavailable") so supervision does not restart it, and tries again every
// replay.retry_s until the file takes writes and replay.min_free_mb are free; then it reopens the
// store from the file and goes on (docs/REPLAY.md). Single-threaded.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "core/bus/node.h"
#include "replay/options.h"

namespace lane::replay {

// What keeps `db_path` from taking writes now, in a few words; "" when it can: the directory or
// file is not writable, less than min_free_bytes are free there, or a probe transaction fails.
std::string storage_problem(const std::string& db_path, int64_t min_free_bytes);

// Heartbeats until storage_problem() is "" (returns true) or stop() (returns false).
bool wait_for_storage(Node& node, const ReplayOptions& o, const std::string& why, const std::function<bool()>& stop);

}  // namespace lane::replay
