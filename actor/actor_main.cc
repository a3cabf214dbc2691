// lane-actor: one Bullet task with two EGL cameras, acting with the learner's newest policy and
// publishing every step on LCM (see actor_service.h).
#include <spdlog/spdlog.h>

#include "actor/actor_service.h"
#include "core/cli.h"
#include "core/log.h"
#include "core/signals.h"
#include "core/transport.h"

int main(int argc, char** argv) {
  CLI::App app{"LaNE actor: simulated task + cameras + policy inference, publishes LANE_TRANSITION", "lane-actor"};
  lane::CommonOptions common;
  lane::add_common_options(app, common);
  int id = 0;
  app.add_option("--id", id, "actor id (0..63)")->check(CLI::Range(0, 63));
  int64_t start_steps = 0;
  app.add_option("--start-steps", start_steps,
                 "training steps this actor id already has in the run (a restart or resume; scripts/lane reads "
                 "them from the replay's DB)")
      ->check(CLI::NonNegativeNumber);
  return lane::run_cli(app, argc, argv, [&] {
    lane::Config cfg;
    lane::EnvConfig env_cfg;
    lane::ActorConfig actor_cfg;
    lane::register_env_config(cfg, &env_cfg);
    lane::register_actor_config(cfg, &actor_cfg);
    lane::apply_config(cfg, common);
    actor_cfg.id = id;
    actor_cfg.start_steps = start_steps;
    if (lane::config_check_only(common, "lane-actor")) return 0;
    lane::init_logging("actor-" + std::to_string(id), common.log_level);
    lane::install_stop_handlers();
    auto transport = lane::make_lcm_transport(lane::lcm_url(common));
    lane::Node node(*transport, "actor-" + std::to_string(id));
    lane::ActorService actor(node, lane::make_env(env_cfg), actor_cfg);
    return actor.run();
  });
}
