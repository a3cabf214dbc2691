// LANE_CONTROL commands (pause, resume, checkpoint, evaluate, shutdown): publishing them and
// telling who they are for. Authenticity and freshness are the Node's (core/bus/envelope.h), as for
// every message. Stateless; thread-safe.
#pragma once

#include <string>

#include "core/bus/node.h"
#include "lane/control_t.hpp"

namespace lane {

// Publishes `command` for `target` ("" or "*" = everyone).
void publish_control(Node& node, const std::string& command, const std::string& target);

// True when the command is addressed to a process with this role and sender id.
bool control_targets(const control_t& c, const std::string& role, const std::string& sender);

}  // namespace lane
