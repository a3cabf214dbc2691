// spdlog set-up shared by every process: one line per event on stderr, tagged with the role.
#pragma once

#include <string>

namespace lane {

// level: trace, debug, info, warn, error. Throws ConfigError on anything else.
void init_logging(const std::string& role, const std::string& level);

}  // namespace lane
