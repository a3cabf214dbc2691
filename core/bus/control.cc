#include "core/bus/control.h"

#include "core/bus/channels.h"

namespace lane {

void publish_control(Node& node, const std::string& command, const std::string& target) {
  control_t c;
  c.command = command;
  c.target = target;
  node.publish(channel::kControl, c);
}

bool control_targets(const control_t& c, const std::string& role, const std::string& sender) {
  return c.target.empty() || c.target == "*" || c.target == role || c.target == sender;
}

}  // namespace lane
