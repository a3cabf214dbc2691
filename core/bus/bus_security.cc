#include "core/bus/bus_security.h"

#include <spdlog/spdlog.h>

#include <cctype>
#include <cstdlib>

namespace lane {

void register_bus_security(Config& cfg, BusSecurity* s, bool owner) {
  if (!owner) cfg.set_borrowing(true);
  cfg.add("security.auth", &s->auth,
          "authenticate every bus message (MAC and replay check); false only on a trusted network");
  cfg.add("security.key_file", &s->key_file, "bus key file, mode 0600 (empty: $LANE_KEY_FILE; lane train makes one)");
  cfg.add("security.max_clock_skew_s", &s->max_clock_skew_s, 0.0, 86400.0,
          "a new sender's messages may be stamped this long before this process started");
  cfg.add("security.run_id", &s->run_id,
          "the run's id, 32 hex characters, bound into every MAC (empty: $LANE_RUN_ID; lane train makes one per run, "
          "runs/<name>/run_id); with neither, the key alone");
  if (!owner) cfg.set_borrowing(false);
}

std::string bus_run_id(const std::string& configured) {
  std::string id = configured;
  if (id.empty())
    if (const char* env = std::getenv("LANE_RUN_ID")) id = env;
  bool hex = id.empty() || id.size() == 32;
  for (char c : id) hex = hex && std::isxdigit(static_cast<unsigned char>(c));
  if (!hex) throw MacKeyError("the run id (security.run_id or $LANE_RUN_ID) must be 32 hex characters, got '" + id + "'");
  return id;
}

std::optional<MacKey> bus_key(const BusSecurity& s, const std::string& prog) {
  if (!s.auth) {
    spdlog::warn("{}: security.auth is off: any host that reaches the bus can forge or replay messages", prog);
    return std::nullopt;
  }
  const std::string run_id = bus_run_id(s.run_id);
  auto key = MacKey::load(s.key_file);
  if (!key)
    throw MacKeyError("security.auth is on and no bus key is given (security.key_file or $LANE_KEY_FILE; "
                      "lane train makes one per run): refusing to run unauthenticated");
  return run_id.empty() ? key : key->for_run(run_id);
}

}  // namespace lane
