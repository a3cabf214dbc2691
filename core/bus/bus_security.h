// The security.* keys every service reads (the learner owns the section): the bus key and the
// switch that turns authentication off for a trusted network (docs/SECURITY.md).
#pragma once

#include <optional>
#include <string>

#include "core/config.h"
#include "core/bus/mac.h"

namespace lane {

struct BusSecurity {
  bool auth = true;               // security.auth: sign and verify every message
  std::string key_file;           // security.key_file (empty: $LANE_KEY_FILE)
  double max_clock_skew_s = 10;   // security.max_clock_skew_s (core/bus/envelope.h ReplayGuard)
  std::string run_id;             // security.run_id (empty: $LANE_RUN_ID), bound into every MAC
};

// Registers security.auth, security.key_file, security.max_clock_skew_s and security.run_id;
// `owner` makes this binary the checker of the section (unknown security.* keys are errors there).
void register_bus_security(Config& cfg, BusSecurity* s, bool owner);

// `configured` (security.run_id), else $LANE_RUN_ID, else ""; throws MacKeyError unless it is
// empty or 32 hex characters.
std::string bus_run_id(const std::string& configured);

// The key this process's Node signs and verifies with: none when auth is off (one warning line);
// else key_file, else $LANE_KEY_FILE, as the run's key (MacKey::for_run) when bus_run_id names one.
// Fails closed: throws MacKeyError (one line) when auth is on and neither names a key, and for
// a bad or exposed key file.
std::optional<MacKey> bus_key(const BusSecurity& s, const std::string& prog);

}  // namespace lane
