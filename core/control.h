// LANE_CONTROL commands (pause, resume, checkpoint, evaluate, shutdown): building, signing and
// checking them. The MAC covers command, target, sender, seq and utime, so a recorded command
// cannot be replayed under another header. Stateless; thread-safe.
#pragma once

#include <optional>
#include <string>

#include "core/mac.h"
#include "core/node.h"
#include "lane/control_t.hpp"

namespace lane {

// Publishes `command` for `target` ("" or "*" = everyone), signed when key is set.
void publish_control(Node& node, const std::string& command, const std::string& target,
                     const std::optional<MacKey>& key);

// True when the command is addressed to a process with this role and sender id.
bool control_targets(const control_t& c, const std::string& role, const std::string& sender);

// With a key: the MAC must verify. Without a key: unsigned commands are accepted.
bool control_authentic(const control_t& c, const std::optional<MacKey>& key);

}  // namespace lane
