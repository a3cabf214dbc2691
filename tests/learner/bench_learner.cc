// lane-bench-learner: SAC updates per second end to end (batches from a real lane-replay over
// LCM + assembly + update) next to the pure update on a batch already in memory, in the same run.
// Run inside a private network namespace: scripts/netns build-x/bin/lane-bench-learner
// It starts lane-replay (temp DB) and fills it with lane-replay-testactor (2 x 64x64 cameras, 7-d
// actions, demos + online episodes), then measures. Figures: one JSON object per line.
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "core/batch_client.h"
#include "core/cli.h"
#include "core/clock.h"
#include "core/nn/optim.h"
#include "core/node.h"
#include "core/transport.h"
#include "learner/sac_agent.h"

namespace {

std::string bin_dir(const char* argv0) {
  if (const char* b = std::getenv("LANE_BIN")) return b;
  std::string s(argv0);
  auto p = s.rfind('/');
  return p == std::string::npos ? "." : s.substr(0, p);
}

int sh(const std::string& cmd) { return std::system(cmd.c_str()); }

}  // namespace

int run(const char* argv0, int n, int hidden);

int main(int argc, char** argv) {
  CLI::App app{"Learner updates/s end to end (batches from lane-replay over LCM) vs the pure update",
               "lane-bench-learner"};
  int n = 20, hidden = 256;
  app.add_option("--updates", n, "timed updates")->check(CLI::Range(1, 100000));
  app.add_option("--hidden", hidden, "MLP width")->check(CLI::Range(8, 4096));
  return lane::run_cli(app, argc, argv, [&] { return run(argv[0], n, hidden); });
}

int run(const char* argv0, int n, int hidden) {
  if (!std::getenv("LANE_IN_NETNS")) {
    std::fprintf(stderr, "lane-bench-learner: run inside scripts/netns (it publishes LCM)\n");
    return 2;
  }
  const std::string bin = bin_dir(argv0);
  char tmpl[] = "/tmp/lane-bench-learner-XXXXXX";
  const std::string dir = mkdtemp(tmpl);
  pid_t replay = fork();
  if (replay == 0) {
    execl((bin + "/lane-replay").c_str(), "lane-replay", "--db", (dir + "/lane.db").c_str(), "--log-level", "warn",
          "--set", "replay.commit_ms=5", "--set", "replay.demo_fraction=0.15", nullptr);
    _exit(127);
  }
  const std::string actor = bin + "/lane-replay-testactor --timeout-s 120 --resend-ms 300 --steps 50 ";
  if (sh(actor + "--actor-id 9 --demo --goal --episodes 5") != 0 || sh(actor + "--actor-id 1 --episodes 40") != 0) {
    std::fprintf(stderr, "lane-bench-learner: filling the replay failed\n");
    kill(replay, SIGTERM);
    return 1;
  }
  lane::nn::set_num_threads(2);
  lane::learner::SacConfig c;
  c.spec.hidden = hidden;
  lane::learner::SacAgent agent(c);
  auto transport = lane::make_lcm_transport(lane::default_lcm_url());
  lane::Node node(*transport, "bench-learner");
  lane::BatchClientOptions bo;
  bo.client = "bench-learner";
  bo.batch_size = c.batch_size;
  lane::BatchClient client(node, bo);
  lane::learner::TrainBatch tb;
  std::string why;
  auto first = client.take(30);
  if (!first || !lane::learner::from_batch(*first, c.spec, tb, &why)) {
    std::fprintf(stderr, "lane-bench-learner: no usable batch (%s)\n", why.c_str());
    kill(replay, SIGTERM);
    return 1;
  }
  for (int i = 0; i < 2; ++i) agent.update(tb);  // warm-up
  // Pure update: the same prepared batch, no transport.
  double t0 = lane::mono_s();
  for (int i = 0; i < n; ++i) agent.update(tb);
  const double pure = (lane::mono_s() - t0) / n;
  // End to end: take (wait + reassembly + decode), convert, update.
  double wire = 0;
  int lost = 0;
  t0 = lane::mono_s();
  for (int i = 0; i < n; ++i) {
    double a = lane::mono_s();
    auto b = client.take(30);
    if (!b || !lane::learner::from_batch(*b, c.spec, tb, &why)) {
      ++lost;
      continue;
    }
    wire += lane::mono_s() - a;
    agent.update(tb);
  }
  const double e2e = (lane::mono_s() - t0) / n;
  kill(replay, SIGTERM);
  waitpid(replay, nullptr, 0);
  sh("rm -rf " + dir);
  const std::string cfg = "\"config\": \"2x64x64 cams, batch 128, hidden " + std::to_string(hidden) + ", 2 threads\"";
  std::printf("{\"bench\": \"learner\", \"name\": \"pure_update_ms\", \"value\": %.2f, \"unit\": \"ms\", \"n\": %d, %s}\n",
              pure * 1e3, n, cfg.c_str());
  std::printf("{\"bench\": \"learner\", \"name\": \"updates_per_s\", \"value\": %.3f, \"unit\": \"1/s\", \"baseline\": %.3f, \"n\": %d, %s}\n",
              1.0 / e2e, 1.0 / pure, n, cfg.c_str());
  std::printf("{\"bench\": \"learner\", \"name\": \"wire_overhead_fraction\", \"value\": %.4f, \"unit\": \"1\", \"ratio\": %.4f, \"n\": %d, \"lost\": %d, %s}\n",
              (e2e - pure) / pure, wire / n / pure, n, lost, cfg.c_str());
  return 0;
}
