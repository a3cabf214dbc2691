// Command-line front of every binary: CLI11 with the common options (--config, --set,
// --lcm-url, --log-level), and a guard that turns configuration and usage errors into one line
// on stderr and exit code 2 (other errors: one line, exit 1).
#pragma once

#include <CLI/CLI.hpp>

#include <functional>
#include <string>
#include <vector>

#include "core/config.h"

namespace lane {

struct CommonOptions {
  std::string config_path;
  std::vector<std::string> sets;
  std::string lcm_url;
  std::string log_level = "info";
  bool check_config = false;  // --check-config: validate the configuration, start nothing
  bool print_config = false;  // --print-config: every key, its value and help, start nothing
};

// --config, --set, --check-config, --print-config, --lcm-url, --log-level.
void add_common_options(CLI::App& app, CommonOptions& o);
// Only --lcm-url and --log-level, for tools without a config.
void add_transport_options(CLI::App& app, CommonOptions& o);

// Loads o.config_path (when given) then applies o.sets; throws ConfigError.
void apply_config(Config& cfg, const CommonOptions& o);

// With --check-config: prints "<prog>: config OK"; with --print-config: every key the binary
// reads, its value after --config / --set, and its help. Either returns true; the caller then
// exits 0 before opening any database or transport. Call it after the binary's own config checks.
bool config_check_only(const CommonOptions& o, const Config& cfg, const std::string& prog);


// Parses argv and runs body. --help prints help and returns 0.
int run_cli(CLI::App& app, int argc, char** argv, const std::function<int()>& body);

}  // namespace lane
