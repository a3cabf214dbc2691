#include "core/cli.h"

#include <spdlog/spdlog.h>

#include <iostream>

#include "core/log.h"

namespace lane {

void add_common_options(CLI::App& app, CommonOptions& o) {
  app.add_option("--config", o.config_path, "YAML config file (sections: run, env, actor, replay, ...)");
  app.add_option("--set", o.sets, "override one config key: section.key=value (repeatable)");
  app.add_flag("--check-config", o.check_config, "check the configuration (--config and --set), then exit 0 without starting");
  app.add_flag("--print-config", o.print_config,
               "print every config key this binary reads, its value after --config and --set, and its help; then exit 0");
  add_transport_options(app, o);
}

void add_transport_options(CLI::App& app, CommonOptions& o) {
  app.add_option("--lcm-url", o.lcm_url, "LCM URL (default: $LCM_DEFAULT_URL or udpm ttl=0)");
  app.add_option("--log-level", o.log_level, "trace, debug, info, warn, error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}));
}

void apply_config(Config& cfg, const CommonOptions& o) {
  if (!o.config_path.empty()) cfg.load_file(o.config_path);
  cfg.set_all(o.sets);
}

bool config_check_only(const CommonOptions& o, const Config& cfg, const std::string& prog) {
  if (o.print_config) std::cout << cfg.help();
  if (o.check_config) std::cout << prog << ": config OK\n";
  return o.check_config || o.print_config;
}

int run_cli(CLI::App& app, int argc, char** argv, const std::function<int()>& body) {
  const std::string prog = app.get_name();
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::cout << app.help();
    return 0;
  } catch (const CLI::CallForAllHelp&) {
    std::cout << app.help("", CLI::AppFormatMode::All);
    return 0;
  } catch (const CLI::ParseError& e) {
    std::cerr << prog << ": " << e.what() << " (see --help)\n";
    return 2;
  }
  try {
    return body();
  } catch (const ConfigError& e) {
    std::cerr << prog << ": config: " << e.what() << "\n";
    return 2;
  } catch (const UsageError& e) {
    std::cerr << prog << ": " << e.what() << "\n";
    return 2;
  } catch (const CLI::ParseError& e) {
    std::cerr << prog << ": " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << prog << ": error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace lane
