// lane-replay: the experience store service (docs/REPLAY.md).
#include <spdlog/spdlog.h>

#include "core/bus/bus_security.h"
#include "core/cli.h"
#include "core/clock.h"
#include "core/log.h"
#include "core/bus/node.h"
#include "core/signals.h"
#include "core/bus/transport.h"
#include "replay/replay_store.h"
#include "replay/service.h"
#include "replay/storage_outage.h"

int main(int argc, char** argv) {
  CLI::App app{"lane-replay: durable experience store (SQLite) and batch service over LCM", "lane-replay"};
  lane::CommonOptions common;
  lane::add_common_options(app, common);
  std::string db, demos;
  bool exit_after_import = false;
  app.add_option("--db", db, "SQLite database (overrides replay.db)");
  app.add_option("--import-demos", demos, "copy the records of this demo file (RecordDb format) as demos, then serve");
  app.add_flag("--exit-after-import", exit_after_import, "exit after --import-demos instead of serving");
  return lane::run_cli(app, argc, argv, [&] {
    lane::Config cfg;
    lane::replay::ReplayOptions o;
    o.add_to(cfg);
    lane::BusSecurity security;
    lane::register_bus_security(cfg, &security, /*owner=*/false);
    lane::apply_config(cfg, common);
    o.width = o.height;  // square cameras (env.image_size)
    if (!db.empty()) o.db_path = db;
    if (lane::config_check_only(common, cfg, "lane-replay")) return 0;
    lane::init_logging("replay", common.log_level);
    lane::install_stop_handlers();
    if (!demos.empty()) {
      lane::replay::ReplayStore store(o);
      int64_t n = store.import_demos(demos);
      spdlog::info("imported {} demo records from {} ({} demo tuples)", n, demos, store.index().demo_set().size());
      if (exit_after_import) return 0;
    }
    auto key = lane::bus_key(security, "lane-replay");  // the bus from here on: a key, or a refusal
    auto transport = lane::make_lcm_transport(lane::lcm_url(common.lcm_url));
    lane::Node node(*transport, "replay", key, security.max_clock_skew_s);
    auto stop = [] { return lane::stop_requested(); };
    // A storage outage (storage_outage.h) closes the store; it is reopened from the file after.
    std::string outage;
    double outage_since = 0;
    bool first = true;
    while (!stop()) {
      try {
        lane::replay::ReplayStore store(o);
        if (first)
          spdlog::info("store {}: {} records, {} tuples ({} demo), capacity {}", o.db_path, store.index().records(),
                       store.index().tuples(), store.index().demo_set().size(), o.capacity);
        first = false;
        if (!outage.empty()) {
          spdlog::info("{} takes writes again after {:.0f} s: storing and acking", o.db_path,
                       lane::mono_s() - outage_since);
          outage.clear();
        }
        lane::replay::ReplayService service(node, store);
        service.run(stop);
        spdlog::info("stopped: {} records, {} tuples", store.index().records(), store.index().tuples());
        break;
      } catch (const lane::StorageError& e) {
        if (!e.unavailable()) throw;
        if (outage.empty()) {
          outage_since = lane::mono_s();
          spdlog::error("{} cannot take writes ({}): nothing is stored or acked, the actors keep their records; "
                        "trying again every {} s", o.db_path, e.what(), o.retry_s);
        }
        outage = e.what();
        if (!lane::replay::wait_for_storage(node, o, outage, stop)) break;
      }
    }
    return 0;
  });
}
