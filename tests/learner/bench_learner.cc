// lane-bench-learner: SAC updates per second end to end (batches from a real lane-replay over
// LCM + assembly + update) next to the pure update on a batch already in memory, in the same run.
// Run inside a private network namespace: scripts/netns build-x/bin/lane-bench-learner
// It starts lane-replay (temp DB) and fills it with lane-replay-testactor (2 x 64x64 cameras, 7-d
// actions, demos + online episodes), then measures. Figures: one JSON object per line.
// --online-target also times the pure update with learner.target_encoder=false in each round,
// beside the default's, on the same batch: pure_update_online_target_ms with its baseline.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <random>
#include <string>

#include "core/bus/batch_client.h"
#include "core/cli.h"
#include "core/clock.h"
#include "core/nn/conv_kernels.h"
#include "core/nn/optim.h"
#include "core/bus/node.h"
#include "core/bus/transport.h"
#include "learner/sac_agent.h"

namespace {

std::string bin_dir(const char* argv0) {
  if (const char* b = std::getenv("LANE_BIN")) return b;
  std::string s(argv0);
  auto p = s.rfind('/');
  return p == std::string::npos ? "." : s.substr(0, p);
}

int sh(const std::string& cmd) { return std::system(cmd.c_str()); }

// CPU seconds (user + system) a process has used so far, from /proc/<pid>/stat.
double cpu_s(pid_t pid) {
  FILE* f = std::fopen(("/proc/" + std::to_string(pid) + "/stat").c_str(), "r");
  if (!f) return 0;
  char buf[1024];
  size_t n = std::fread(buf, 1, sizeof buf - 1, f);
  std::fclose(f);
  buf[n] = 0;
  const char* p = std::strrchr(buf, ')');  // the command name may contain spaces
  unsigned long ut = 0, st = 0;
  if (!p || std::sscanf(p + 2, "%*c %*d %*d %*d %*d %*d %*u %*u %*u %*u %*u %lu %lu", &ut, &st) != 2) return 0;
  return double(ut + st) / double(sysconf(_SC_CLK_TCK));
}

}  // namespace

int run(const char* argv0, int n, int rounds, int hidden, bool critic_layernorm, bool online_target);

int main(int argc, char** argv) {
  CLI::App app{"Learner updates/s end to end (batches from lane-replay over LCM) vs the pure update",
               "lane-bench-learner"};
  int n = 30, rounds = 3, hidden = 256;
  bool critic_layernorm = false;
  app.add_option("--updates", n, "timed updates per phase")->check(CLI::Range(1, 100000));
  app.add_option("--rounds", rounds, "rounds of (pure phase, end-to-end phase)")->check(CLI::Range(1, 1000));
  app.add_option("--hidden", hidden, "MLP width")->check(CLI::Range(8, 4096));
  app.add_flag("--critic-layernorm", critic_layernorm, "critics with LayerNorm (learner.critic_layernorm)");
  bool bf16 = false;
  app.add_flag("--bf16", bf16, "bfloat16 conv kernels (learner.bf16)");
  bool online_target = false;
  app.add_flag("--online-target", online_target,
               "also time the pure update with learner.target_encoder=false, alternated with the default's");
  return lane::run_cli(app, argc, argv, [&] {
    if (bf16 && !lane::nn::kernels::set_bf16(true)) {
      std::fprintf(stderr, "lane-bench-learner: --bf16: this build or CPU has no AVX-512 BF16 kernels\n");
      return 2;
    }
    return run(argv[0], n, rounds, hidden, critic_layernorm, online_target);
  });
}

int run(const char* argv0, int n, int rounds, int hidden, bool critic_layernorm, bool online_target) {
  if (!std::getenv("LANE_IN_NETNS")) {
    std::fprintf(stderr, "lane-bench-learner: run inside scripts/netns (it publishes LCM)\n");
    return 2;
  }
  const std::string bin = bin_dir(argv0);
  char tmpl[] = "/tmp/lane-bench-learner-XXXXXX";
  const std::string dir = mkdtemp(tmpl);
  // The bus is authenticated (docs/SECURITY.md): a fresh key for the replay, its test actors and
  // this process, as lane train makes one per run.
  const std::string key = dir + "/lane.key";
  {
    std::random_device rd;
    char hex[65];
    for (int i = 0; i < 32; ++i) std::snprintf(hex + 2 * i, 3, "%02x", unsigned(rd() & 0xff));
    const int fd = open(key.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW, 0600);
    if (fd < 0 || write(fd, hex, 64) != 64 || close(fd) != 0) {
      std::fprintf(stderr, "lane-bench-learner: cannot write %s\n", key.c_str());
      return 1;
    }
    setenv("LANE_KEY_FILE", key.c_str(), 1);
  }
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
  c.critic_layernorm = critic_layernorm;
  lane::learner::SacAgent agent(c);
  auto transport = lane::make_lcm_transport(lane::default_lcm_url());
  lane::Node node(*transport, "bench-learner", lane::MacKey::load(key));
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
  std::optional<lane::learner::SacAgent> agent_online;  // only with --online-target
  if (online_target) {
    lane::learner::SacConfig co = c;
    co.target_encoder = false;
    agent_online.emplace(co);
  }
  for (int i = 0; i < 2; ++i) {  // warm-up
    agent.update(tb);
    if (agent_online) agent_online->update(tb);
  }
  // Rounds of (pure phase, end-to-end phase) so that drift in machine speed hits both alike.
  const lane::learner::TrainBatch fixed = tb;
  double pure_s = 0, online_s = 0, e2e_s = 0, take_s = 0, convert_s = 0, update_s = 0, replay_cpu = 0, self_cpu = 0;
  int lost = 0;
  for (int round = 0; round < rounds; ++round) {
    double t0 = lane::mono_s();
    for (int i = 0; i < n; ++i) agent.update(fixed);  // pure: the same prepared batch, no transport
    pure_s += lane::mono_s() - t0;
    if (online_target) {
      t0 = lane::mono_s();
      for (int i = 0; i < n; ++i) agent_online->update(fixed);
      online_s += lane::mono_s() - t0;
    }
    const double replay_cpu0 = cpu_s(replay), self_cpu0 = cpu_s(getpid());
    t0 = lane::mono_s();
    for (int i = 0; i < n; ++i) {  // end to end: take (wait + reassembly + decode), convert, update
      const double a = lane::mono_s();
      auto b = client.take(30);
      const double taken = lane::mono_s();
      if (!b || !lane::learner::from_batch(*b, c.spec, tb, &why)) {
        ++lost;
        continue;
      }
      const double converted = lane::mono_s();
      take_s += taken - a;
      convert_s += converted - taken;
      agent.update(tb);
      update_s += lane::mono_s() - converted;
    }
    e2e_s += lane::mono_s() - t0;
    replay_cpu += cpu_s(replay) - replay_cpu0;
    self_cpu += cpu_s(getpid()) - self_cpu0;
  }
  n *= rounds;  // updates timed per phase kind, over all rounds
  const double pure = pure_s / n, e2e = e2e_s / n;
  kill(replay, SIGTERM);
  waitpid(replay, nullptr, 0);
  sh("rm -rf " + dir);
  const std::string cfg = "\"config\": \"2x64x64 cams, batch 128, hidden " + std::to_string(hidden) +
                          (critic_layernorm ? ", critic LayerNorm" : "") + ", 2 threads, " + std::to_string(rounds) +
                          " rounds of " + std::to_string(n / rounds) + "\"";
  std::printf("{\"bench\": \"learner\", \"name\": \"pure_update_ms\", \"value\": %.2f, \"unit\": \"ms\", \"n\": %d, %s}\n",
              pure * 1e3, n, cfg.c_str());
  if (online_target)
    std::printf("{\"bench\": \"learner\", \"name\": \"pure_update_online_target_ms\", \"value\": %.2f, \"unit\": \"ms\", "
                "\"baseline\": %.2f, \"ratio\": %.4f, \"n\": %d, %s}\n",
                online_s / n * 1e3, pure * 1e3, pure / (online_s / n), n, cfg.c_str());
  std::printf("{\"bench\": \"learner\", \"name\": \"updates_per_s\", \"value\": %.3f, \"unit\": \"1/s\", \"baseline\": %.3f, \"n\": %d, %s}\n",
              1.0 / e2e, 1.0 / pure, n, cfg.c_str());
  std::printf("{\"bench\": \"learner\", \"name\": \"wire_overhead_fraction\", \"value\": %.4f, \"unit\": \"1\", \"ratio\": %.4f, \"n\": %d, \"lost\": %d, %s}\n",
              (e2e - pure) / pure, (take_s + convert_s) / n / pure, n, lost, cfg.c_str());
  std::printf("{\"bench\": \"learner\", \"name\": \"e2e_breakdown_ms\", \"take\": %.2f, \"convert\": %.2f, "
              "\"update\": %.2f, \"replay_cpu\": %.2f, \"learner_cpu\": %.2f, \"unit\": \"ms per update\", \"n\": %d, "
              "\"rerequests\": %llu, %s}\n",
              take_s / n * 1e3, convert_s / n * 1e3, update_s / n * 1e3, replay_cpu / n * 1e3,
              self_cpu / n * 1e3, n, static_cast<unsigned long long>(client.stats().rerequests + client.stats().request_resends),
              cfg.c_str());
  return 0;
}
