// lane-actor: one Bullet task with two EGL cameras, acting with the learner's newest policy and
// publishing every step on LCM (see actor_service.h).
#include <spdlog/spdlog.h>

#include "actor/actor_claim.h"
#include "actor/actor_service.h"
#include "core/bus/bus_security.h"
#include "core/cli.h"
#include "core/log.h"
#include "core/signals.h"
#include "core/bus/transport.h"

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
  double claim_s = 2.5, wait_replay_s = 600;
  app.add_option("--claim-s", claim_s,
                 "listen this long for another live actor with this id before publishing (heartbeats are 1 Hz)")
      ->check(CLI::Range(0.0, 60.0));
  app.add_option("--wait-replay-s", wait_replay_s, "give up when no LANE_ACK from the replay came in this long")
      ->check(CLI::Range(1.0, 86400.0));
  return lane::run_cli(app, argc, argv, [&] {
    lane::Config cfg;
    lane::EnvConfig env_cfg;
    lane::ActorConfig actor_cfg;
    lane::register_env_config(cfg, &env_cfg);
    lane::register_actor_config(cfg, &actor_cfg);
    lane::BusSecurity security;
    lane::register_bus_security(cfg, &security, /*owner=*/false);
    lane::apply_config(cfg, common);
    actor_cfg.id = id;
    actor_cfg.start_steps = start_steps;
    if (lane::config_check_only(common, cfg, "lane-actor")) return 0;
    lane::init_logging("actor-" + std::to_string(id), common.log_level);
    lane::install_stop_handlers();
    auto key = lane::bus_key(security, "lane-actor");
    auto env = lane::make_env(env_cfg);
    auto transport = lane::make_lcm_transport(lane::lcm_url(common.lcm_url));
    lane::Node node(*transport, "actor-" + std::to_string(id), key, security.max_clock_skew_s);
    actor_cfg.epoch = lane::claim_actor_id(node, id, claim_s, wait_replay_s, [] { return lane::stop_requested(); });
    if (actor_cfg.epoch == 0) return 0;  // stopped while waiting
    lane::ActorService actor(node, std::move(env), actor_cfg);
    return actor.run();
  });
}
