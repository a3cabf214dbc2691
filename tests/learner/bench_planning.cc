// lane-bench-planning: milliseconds per action at a planning actor (TdmpcPolicy::act: encode two
// 64x64 cameras, then MPPI over the TD-MPC latent model) at MoDem's sizes and smaller ones,
// against the SAC actor's Policy::act (the default PolicySpec) measured in the same run. One
// thread, as actors run. Figures: one JSON object per line (docs/BENCHMARKS.md).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include "core/cli.h"
#include "core/nn/conv_kernels.h"
#include "core/nn/optim.h"
#include "core/policy/policy.h"
#include "core/policy/tdmpc_policy.h"

namespace {

using Clock = std::chrono::steady_clock;

// Median milliseconds of one call: 2 warm-up calls, then as many as fit in budget_s (at least
// min_calls, at most max_calls).
double median_ms(const std::function<void()>& call, double budget_s, int min_calls, int max_calls, int& n) {
  for (int i = 0; i < 2; ++i) call();
  std::vector<double> ms;
  const auto start = Clock::now();
  while (int(ms.size()) < max_calls &&
         (int(ms.size()) < min_calls || std::chrono::duration<double>(Clock::now() - start).count() < budget_s)) {
    const auto t0 = Clock::now();
    call();
    ms.push_back(1e3 * std::chrono::duration<double>(Clock::now() - t0).count());
  }
  n = int(ms.size());
  std::nth_element(ms.begin(), ms.begin() + std::ptrdiff_t(ms.size() / 2), ms.end());
  return ms[ms.size() / 2];
}

void fill_params(const lane::nn::ParamList<float>& ps, std::mt19937& rng) {
  std::normal_distribution<float> n(0.f, 0.05f);
  for (auto* p : ps)
    for (Eigen::Index i = 0; i < p->value.size(); ++i) p->value.data()[i] = n(rng);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"lane-bench-planning: ms per action of TD-MPC's MPPI planning actor vs the SAC actor's policy",
               "lane-bench-planning"};
  double budget_s = 3;
  int min_calls = 20, proprio = 8;
  app.add_option("--budget-s", budget_s, "seconds of timed calls per setting (at least --min-calls)")
      ->check(CLI::Range(0.0, 600.0));
  app.add_option("--min-calls", min_calls, "fewest timed calls per setting")->check(CLI::Range(1, 100000));
  app.add_option("--proprio", proprio, "proprio_dim of the TD-MPC model (lift's pose: 8)")->check(CLI::Range(0, 64));
  return lane::run_cli(app, argc, argv, [&]() -> int {
    lane::nn::set_num_threads(1);
    std::mt19937 rng(1);
    const int max_calls = std::max(min_calls, 2000);

    // The observation: two 64x64 cameras (camera-major) and the proprio vector.
    std::vector<uint8_t> images(size_t(2 * 64 * 64 * 3));
    for (auto& b : images) b = uint8_t(rng() & 0xff);
    std::vector<float> prop(size_t(std::max(proprio, 1)), 0.1f);

    // Baseline: the SAC actor's policy as lane-actor runs it (default spec, sampled action).
    const lane::PolicySpec sac_spec;
    double sac_ms = 0;
    {
      lane::Policy sac = [&] {
        lane::nn::Sequential<float> enc = lane::make_policy_encoder(sac_spec), actor = lane::make_policy_actor(sac_spec);
        std::vector<uint8_t> b = lane::encode_policy(sac_spec, lane::nn::join(enc.params(), actor.params()));
        lane::Policy p = lane::Policy::from_bytes(b);
        fill_params(p.params(), rng);
        return p;
      }();
      std::vector<float> a(size_t(sac_spec.action_dim));
      std::vector<float> sac_prop(size_t(std::max(sac_spec.proprio_dim, 1)), 0.1f);
      int n = 0;
      sac_ms = median_ms([&] { sac.act(images.data(), sac_prop.data(), false, rng, a.data()); }, budget_s, min_calls,
                         max_calls, n);
      std::printf("{\"bench\": \"planning\", \"name\": \"sac_act_ms\", \"value\": %.4f, \"unit\": \"ms\", \"n\": %d, "
                  "\"config\": \"default PolicySpec: 2x64x64, filters 32, strides 2x4, feature 32, hidden 256x2, "
                  "proprio %d\"}\n",
                  sac_ms, n, sac_spec.proprio_dim);
      std::fflush(stdout);
    }

    struct Setting {
      int samples, iterations, horizon;
      const char* label;
    };
    // modem.sets plans with 4 iterations (MoDem's Meta-World setting); 6 is MoDem's default.
    const Setting settings[] = {{512, 4, 5, "modem"}, {512, 6, 5, "modem_i6"}, {256, 4, 5, "mid"}, {128, 4, 3, "small"}};
    for (int mlp : {512, 256}) {
      lane::TdmpcSpec s;  // 2 x 64x64 cameras, filters 32, strides {2,2,2,2}, latent 50, enc 256
      s.obs.proprio_dim = proprio;
      s.obs.action_dim = 7;
      s.mlp_dim = mlp;
      lane::TdmpcModel<float> model(s);
      model.init(rng);
      fill_params(model.params(), rng);  // nonzero R and Q, as a trained model has
      const std::vector<uint8_t> bytes = lane::encode_tdmpc_model(s, model);
      std::vector<float> a(7);
      double fp32_ms = 0;  // the last fp32 setting's, the baseline of its bf16 run

      {  // MoDem's seeding phase: pi(z) plus noise, no planning
        lane::TdmpcPolicy p = lane::TdmpcPolicy::from_bytes(bytes);
        int n = 0;
        const double ms = median_ms([&] { p.act_policy(images.data(), prop.data(), 0.1f, rng, a.data()); }, budget_s,
                                    min_calls, max_calls, n);
        std::printf("{\"bench\": \"planning\", \"name\": \"tdmpc_pi_act_ms_mlp%d\", \"value\": %.4f, \"unit\": \"ms\", "
                    "\"n\": %d, \"baseline\": %.4f, \"ratio\": %.3f, \"config\": \"mlp %d, latent 50, enc 256, "
                    "proprio %d, no planning\"}\n",
                    mlp, ms, n, sac_ms, ms / sac_ms, mlp, proprio);
        std::fflush(stdout);
      }
      for (const Setting& st : settings) {
        for (bool bf16 : {false, true}) {
          // bf16 (the wide Linear layers in bfloat16 with fp32 sums, as learner.bf16) at MoDem's
          // scale only, against fp32 of the same setting just before.
          if (bf16 && !(mlp == 512 && std::string(st.label) == "modem")) continue;
          if (bf16 && !lane::nn::kernels::set_bf16(true)) continue;  // no AVX512-BF16 here
          lane::MppiOptions o;
          o.samples = st.samples;
          o.iterations = st.iterations;
          o.horizon = st.horizon;
          o.elites = std::min(64, st.samples);
          lane::TdmpcPolicy p = lane::TdmpcPolicy::from_bytes(bytes, o);
          lane::PlanOptions po;
          po.horizon = st.horizon;
          bool first = true;
          int n = 0;
          const double ms = median_ms(
              [&] {
                p.act(images.data(), prop.data(), po, first, rng, a.data());
                first = false;
              },
              budget_s, min_calls, max_calls, n);
          if (bf16) {
            lane::nn::kernels::set_bf16(false);
            std::printf("{\"bench\": \"planning\", \"name\": \"tdmpc_plan_act_ms_mlp%d_s%d_i%d_h%d_bf16\", "
                        "\"value\": %.3f, \"unit\": \"ms\", \"n\": %d, \"baseline\": %.3f, \"ratio\": %.3f, "
                        "\"config\": \"%s in bf16 (wide Linear layers), baseline: the same in fp32\"}\n",
                        mlp, st.samples, st.iterations, st.horizon, ms, n, fp32_ms, ms / fp32_ms, st.label);
          } else {
            fp32_ms = ms;
            std::printf("{\"bench\": \"planning\", \"name\": \"tdmpc_plan_act_ms_mlp%d_s%d_i%d_h%d\", \"value\": %.3f, "
                        "\"unit\": \"ms\", \"n\": %d, \"baseline\": %.4f, \"ratio\": %.1f, \"config\": \"%s: mlp %d, "
                        "samples %d (+%d pi), elites %d, iterations %d, horizon %d, proprio %d\"}\n",
                        mlp, st.samples, st.iterations, st.horizon, ms, n, sac_ms, ms / sac_ms, st.label, mlp,
                        st.samples, int(o.policy_fraction * float(st.samples)), o.elites, st.iterations, st.horizon,
                        proprio);
          }
          std::fflush(stdout);
        }
      }
    }
    return 0;
  });
}
