// The security.* keys every service reads (the learner owns the section): the bus key and the
// switch that turns authentication off for a trusted network (docs/SECURITY.md).
#pragma once

#include <optional>
#include <string>

#include "core/config.h"
#include "core/mac.h"

namespace lane {

struct BusSecurity {
  bool auth = true;               // security.auth: sign and verify every message
  std::string key_file;           // security.key_file (empty: $LANE_KEY_FILE)
  double max_clock_skew_s = 10;   // security.max_clock_skew_s (core/envelope.h ReplayGuard)
};

// Registers security.auth, security.key_file and security.max_clock_skew_s; `owner` makes this
// binary the checker of the section (unknown security.* keys are errors there).
void register_bus_security(Config& cfg, BusSecurity* s, bool owner);

// The key this process's Node signs and verifies with: none when auth is off; else key_file,
// else $LANE_KEY_FILE; with neither, none and one warning line that the bus is unauthenticated.
// Throws MacKeyError (a one-line reason) for a bad or exposed key file.
std::optional<MacKey> bus_key(const BusSecurity& s, const std::string& prog);

}  // namespace lane
