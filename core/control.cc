#include "core/control.h"

#include "core/channels.h"

namespace lane {
namespace {
std::string signed_text(const control_t& c) {
  return c.command + "|" + c.target + "|" + c.header.sender + "|" + std::to_string(c.header.seq) + "|" +
         std::to_string(c.header.utime);
}
}  // namespace

void publish_control(Node& node, const std::string& command, const std::string& target,
                     const std::optional<MacKey>& key) {
  control_t c;
  c.command = command;
  c.target = target;
  c.mac_size = 0;
  if (!key) {
    node.publish(channel::kControl, c);
    return;
  }
  // Node fills the header at publish; sign a copy carrying the header it will get.
  c.header.sender = node.sender();
  node.publish_with(channel::kControl, c, [&](control_t& m) {
    std::string t = signed_text(m);
    m.mac = key->sign(reinterpret_cast<const uint8_t*>(t.data()), t.size());
    m.mac_size = static_cast<int16_t>(m.mac.size());
  });
}

bool control_targets(const control_t& c, const std::string& role, const std::string& sender) {
  return c.target.empty() || c.target == "*" || c.target == role || c.target == sender;
}

bool control_authentic(const control_t& c, const std::optional<MacKey>& key) {
  if (!key) return true;
  std::string t = signed_text(c);
  return key->verify(reinterpret_cast<const uint8_t*>(t.data()), t.size(), c.mac.data(), c.mac.size());
}

}  // namespace lane
