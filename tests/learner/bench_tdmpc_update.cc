// lane-bench-tdmpc: milliseconds per TD-MPC learner update (TdmpcAgent::update: H-step model
// rollout, consistency / reward / TD losses, BPTT, policy update, EMA) on lift-sized sequences
// (2 x 64x64 cameras, proprio 8, 7 actions) at MoDem's sizes and the scaled-down ones of
// configs/variants/modem.sets, against SAC's pure update at configs/lift.yaml's sizes measured in
// the same run. Two threads, as the learner runs; --bf16 as learner.bf16 (both agents). Figures:
// one JSON object per line.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <vector>

#include "core/cli.h"
#include "core/nn/conv_kernels.h"
#include "core/nn/optim.h"
#include "learner/sac_agent.h"
#include "learner/tdmpc_agent.h"

namespace {

using Clock = std::chrono::steady_clock;

template <class F>
double median_ms(F&& call, int n) {
  call();  // warm-up (sizes every buffer)
  std::vector<double> ms;
  for (int i = 0; i < n; ++i) {
    const auto t0 = Clock::now();
    call();
    ms.push_back(1e3 * std::chrono::duration<double>(Clock::now() - t0).count());
  }
  std::nth_element(ms.begin(), ms.begin() + std::ptrdiff_t(ms.size() / 2), ms.end());
  return ms[ms.size() / 2];
}

lane::PolicySpec lift_obs() {
  lane::PolicySpec s;  // 2 x 64x64 cameras, filters 32, strides 2x4
  s.proprio_dim = 8;
  s.action_dim = 7;
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"lane-bench-tdmpc: ms per TD-MPC learner update vs SAC's update, lift-sized", "lane-bench-tdmpc"};
  int n = 10, threads = 2;
  app.add_option("--updates", n, "timed updates per setting")->check(CLI::Range(1, 10000));
  app.add_option("--threads", threads, "kernel threads (the learner's learner.threads)")->check(CLI::Range(1, 64));
  bool bf16 = false;
  app.add_flag("--bf16", bf16, "bfloat16 conv and wide Linear kernels, for both agents (learner.bf16)");
  return lane::run_cli(app, argc, argv, [&]() -> int {
    if (bf16 && !lane::nn::kernels::set_bf16(true)) {
      std::fprintf(stderr, "lane-bench-tdmpc: --bf16: this build or CPU has no AVX-512 BF16 kernels\n");
      return 2;
    }
    const char* numerics = bf16 ? "bf16" : "fp32";
    lane::nn::set_num_threads(threads);
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(-1.f, 1.f);
    const lane::PolicySpec obs = lift_obs();
    const size_t img = size_t(obs.image_bytes());

    double sac_ms = 0;
    {  // baseline: SAC as configs/lift.yaml trains it (hidden 256, critic LayerNorm, batch 128)
      lane::learner::SacConfig c;
      c.spec = obs;
      c.critic_layernorm = true;
      lane::learner::SacAgent agent(c);
      lane::learner::TrainBatch b;
      b.size = c.batch_size;
      b.obs.resize(img * size_t(b.size));
      b.next_obs.resize(b.obs.size());
      for (auto& p : b.obs) p = uint8_t(rng() & 255);
      for (auto& p : b.next_obs) p = uint8_t(rng() & 255);
      b.proprio = lane::nn::Matf::Random(obs.proprio_dim, b.size);
      b.next_proprio = lane::nn::Matf::Random(obs.proprio_dim, b.size);
      b.action = lane::nn::Matf::Random(obs.action_dim, b.size) * 0.9f;
      b.reward = lane::nn::Matf::Constant(1, b.size, -1.f);
      b.not_done = lane::nn::Matf::Ones(1, b.size);
      b.weight = lane::nn::Matf::Ones(1, b.size);
      sac_ms = median_ms([&] { agent.update(b); }, n);
      std::printf("{\"bench\": \"tdmpc\", \"name\": \"sac_update_ms\", \"value\": %.2f, \"unit\": \"ms\", \"n\": %d, "
                  "\"config\": \"configs/lift.yaml: hidden 256, critic LayerNorm, batch 128, %d threads, %s\"}\n",
                  sac_ms, n, threads, numerics);
      std::fflush(stdout);
    }

    struct Setting {
      int mlp, batch, horizon;
      const char* label;
    };
    for (const Setting& st : {Setting{512, 256, 5, "modem"}, Setting{256, 64, 5, "scaled_b64"},
                              Setting{256, 32, 5, "scaled_b32"}}) {
      lane::learner::TdmpcConfig c;
      c.spec.obs = obs;
      c.spec.mlp_dim = st.mlp;
      c.batch_size = st.batch;
      c.horizon = st.horizon;
      lane::learner::TdmpcAgent agent(c);
      lane::learner::SeqBatch b;
      b.size = st.batch;
      for (int t = 0; t <= st.horizon; ++t) {
        std::vector<uint8_t> o(img * size_t(b.size));
        for (auto& p : o) p = uint8_t(rng() & 255);
        b.obs.push_back(std::move(o));
        b.proprio.push_back(lane::nn::Matf::Random(obs.proprio_dim, b.size));
      }
      for (int t = 0; t < st.horizon; ++t) {
        b.action.push_back(lane::nn::Matf::Random(obs.action_dim, b.size) * 0.9f);
        b.reward.push_back(lane::nn::Matf::Zero(1, b.size));
        b.not_done.push_back(lane::nn::Matf::Ones(1, b.size));
      }
      b.weight = lane::nn::Matf::Ones(1, b.size);
      const int reps = st.batch >= 256 ? std::max(1, n / 3) : n;
      const double ms = median_ms([&] { agent.update(b); }, reps);
      std::printf("{\"bench\": \"tdmpc\", \"name\": \"tdmpc_update_ms_%s\", \"value\": %.2f, \"unit\": \"ms\", "
                  "\"n\": %d, \"baseline\": %.2f, \"ratio\": %.2f, \"config\": \"mlp %d, latent 50, enc 256, %d "
                  "windows of %d, %d threads, %s\"}\n",
                  st.label, ms, reps, sac_ms, ms / sac_ms, st.mlp, st.batch, st.horizon, threads, numerics);
      std::fflush(stdout);
    }
    return 0;
  });
}
