// lane-replay: the experience store service (docs/REPLAY.md).
#include <spdlog/spdlog.h>

#include "core/cli.h"
#include "core/log.h"
#include "core/node.h"
#include "core/signals.h"
#include "core/transport.h"
#include "replay/replay_store.h"
#include "replay/service.h"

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
    lane::apply_config(cfg, common);
    o.width = o.height;  // square cameras (env.image_size)
    if (!db.empty()) o.db_path = db;
    if (lane::config_check_only(common, "lane-replay")) return 0;
    lane::init_logging("replay", common.log_level);
    lane::install_stop_handlers();
    lane::replay::ReplayStore store(o);
    spdlog::info("store {}: {} records, {} tuples ({} demo), capacity {}", o.db_path, store.index().records(),
                 store.index().tuples(), store.index().demo_set().size(), o.capacity);
    if (!demos.empty()) {
      int64_t n = store.import_demos(demos);
      spdlog::info("imported {} demo records from {} ({} demo tuples)", n, demos, store.index().demo_set().size());
      if (exit_after_import) return 0;
    }
    auto transport = lane::make_lcm_transport(lane::lcm_url(common));
    lane::Node node(*transport, "replay");
    lane::replay::ReplayService service(node, store);
    service.run([] { return lane::stop_requested(); });
    spdlog::info("stopped: {} records, {} tuples", store.index().records(), store.index().tuples());
    return 0;
  });
}
