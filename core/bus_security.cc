#include "core/bus_security.h"

#include <spdlog/spdlog.h>

namespace lane {

void register_bus_security(Config& cfg, BusSecurity* s, bool owner) {
  if (!owner) cfg.set_borrowing(true);
  cfg.add("security.auth", &s->auth,
          "authenticate every bus message (MAC and replay check); false only on a trusted network");
  cfg.add("security.key_file", &s->key_file, "bus key file, mode 0600 (empty: $LANE_KEY_FILE; lane train makes one)");
  cfg.add("security.max_clock_skew_s", &s->max_clock_skew_s, 0.0, 86400.0,
          "a new sender's messages may be stamped this long before this process started");
  if (!owner) cfg.set_borrowing(false);
}

std::optional<MacKey> bus_key(const BusSecurity& s, const std::string& prog) {
  if (!s.auth) {
    spdlog::warn("{}: security.auth is off: any host that reaches the bus can forge or replay messages", prog);
    return std::nullopt;
  }
  auto key = MacKey::load(s.key_file);
  if (!key)
    spdlog::warn("{}: no bus key (security.key_file or $LANE_KEY_FILE): messages are unsigned and unsigned ones "
                 "accepted", prog);
  return key;
}

}  // namespace lane
