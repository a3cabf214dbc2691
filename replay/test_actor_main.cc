// lane-replay-testactor: a synthetic actor for tests and benchmarks. Publishes the records of
// `--episodes` episodes through an Outbox (resends until acked) and can drop, duplicate and
// reorder its own publishes. Exits 0 once every record is acked, 1 on timeout. --ack-log
// appends "epoch acked_seq" each time the ack advances (flushed), for kill -9 tests.
#include <cstdio>
#include <random>

#include "core/bus/channels.h"
#include "core/cli.h"
#include "core/clock.h"
#include "core/log.h"
#include "core/bus/node.h"
#include "core/bus/outbox.h"
#include "core/signals.h"
#include "core/bus/transport.h"
#include "lane/ack_t.hpp"
#include "replay/synthetic.h"

int main(int argc, char** argv) {
  CLI::App app{"lane-replay-testactor: lossy synthetic actor for replay tests", "lane-replay-testactor"};
  lane::CommonOptions common;
  lane::add_transport_options(app, common);
  int actor_id = 0, episodes = 10, steps = 50, outbox_cap = 4096, window = 128, seed = 1;
  int64_t epoch = -1, first_episode = 0;
  double drop = 0, dup = 0, reorder = 0, rate = 0, timeout_s = 120, resend_ms = 300;
  bool demo = false, goal = false;
  std::string ack_log;
  lane::replay::RecordShape shape;
  shape.proprio_dim = 0;
  app.add_option("--actor-id", actor_id);
  app.add_option("--epoch", epoch, "actor epoch (default: now in us)");
  app.add_option("--episodes", episodes);
  app.add_option("--first-episode", first_episode);
  app.add_option("--steps", steps, "records per episode");
  app.add_flag("--demo", demo, "mark records as demonstrations");
  app.add_flag("--goal", goal, "episodes end in the goal (terminal) instead of the time limit");
  app.add_option("--drop", drop, "probability of skipping a publish");
  app.add_option("--dup", dup, "probability of publishing twice");
  app.add_option("--reorder", reorder, "probability of holding a record back behind the next");
  app.add_option("--rate", rate, "new records per second (0 = as fast as the outbox allows)");
  app.add_option("--outbox", outbox_cap);
  app.add_option("--window", window, "records sent but not yet acked");
  app.add_option("--resend-ms", resend_ms);
  app.add_option("--timeout-s", timeout_s);
  app.add_option("--seed", seed);
  app.add_option("--ack-log", ack_log);
  app.add_option("--height", shape.height);
  app.add_option("--width", shape.width);
  app.add_option("--cameras", shape.n_cameras);
  app.add_option("--proprio-dim", shape.proprio_dim);
  return lane::run_cli(app, argc, argv, [&] {
    lane::init_logging("testactor", common.log_level);
    lane::install_stop_handlers();
    auto t = lane::make_lcm_transport(lane::lcm_url(common.lcm_url));
    lane::Node node(*t, "testactor-" + std::to_string(actor_id), lane::MacKey::load(""));
    lane::OutboxOptions oo;
    oo.actor_id = actor_id;
    oo.actor_epoch = epoch >= 0 ? epoch : lane::now_us();
    oo.capacity = static_cast<size_t>(outbox_cap);
    oo.resend_timeout_s = resend_ms / 1e3;
    oo.max_in_flight = static_cast<size_t>(window);
    lane::Outbox outbox(oo);
    FILE* log = ack_log.empty() ? nullptr : std::fopen(ack_log.c_str(), "a");
    node.subscribe<lane::ack_t>(
        lane::channel::kAck,
        [&](const lane::ack_t& a) {
          int64_t before = outbox.acked_seq();
          outbox.on_ack(a);
          if (log && outbox.acked_seq() > before) {
            std::fprintf(log, "%lld %lld\n", (long long)oo.actor_epoch, (long long)outbox.acked_seq());
            std::fflush(log);
          }
        },
        lane::channel::kSmallQueue);
    std::mt19937_64 rng(static_cast<uint64_t>(seed));
    std::uniform_real_distribution<double> u(0, 1);
    lane::replay::SyntheticEpisode ep{steps, goal, demo};
    const int64_t total = int64_t(episodes) * steps;
    int64_t made = 0;
    std::vector<lane::transition_t> held;
    const double start = lane::mono_s();
    while (!lane::stop_requested()) {
      double now = lane::mono_s();
      if (now - start > timeout_s) break;
      while (made < total && !outbox.full() && (rate <= 0 || made < (now - start) * rate)) {
        outbox.add(lane::replay::make_record(actor_id, first_episode + made / steps, int(made % steps), ep, shape));
        ++made;
      }
      for (const lane::transition_t* r : outbox.due(now, 64)) {
        if (u(rng) < drop) continue;
        if (u(rng) < reorder) {
          held.push_back(*r);
          continue;
        }
        lane::transition_t copy = *r;
        node.publish(lane::channel::kTransition, copy);
        if (u(rng) < dup) node.publish(lane::channel::kTransition, copy);
        for (auto& h : held) node.publish(lane::channel::kTransition, h);
        held.clear();
      }
      if (made == total && outbox.empty()) break;
      node.spin_once(1);
      while (node.spin_once(0) > 0) {
      }
    }
    if (log) std::fclose(log);
    bool done = made == total && outbox.empty();
    std::printf(
        "{\"actor_id\": %d, \"epoch\": %lld, \"records\": %lld, \"acked_seq\": %lld, \"sends\": %llu, "
        "\"resends\": %llu, \"done\": %s, \"seconds\": %.3f}\n",
        actor_id, (long long)oo.actor_epoch, (long long)made, (long long)outbox.acked_seq(),
        (unsigned long long)outbox.sends(), (unsigned long long)outbox.resends(), done ? "true" : "false",
        lane::mono_s() - start);
    return done ? 0 : 1;
  });
}
