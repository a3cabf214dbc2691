// lane-bench-nn: one full SAC update (twin critics, twin targets, tanh-Gaussian actor, hidden 1024,
// batch 128; forward, backward and Adam) on 32-d features, and the same with the 4-layer conv
// encoder on 2 stacked 64x64 RGB cameras: exactly the work of shared/reference/torch_sac.py.
// Prints one JSON line per figure; --torch-reference runs that script first for a same-run ratio.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <regex>

#include "core/cli.h"
#include "core/nn/conv_kernels.h"
#include "core/nn/conv_kernels_bf16.h"
#include "core/nn/nn.h"
#include "core/nn/parallel.h"

namespace {

using namespace lane::nn;

struct SacWork {
  static constexpr int kB = 128, kA = 7, kH = 1024, kF = 32;
  using Ws = Sequential<float>::Workspace;

  SacWork(std::mt19937& rng, std::vector<int> strides)
      : enc(make_conv_encoder<float>("enc", spec(std::move(strides)))),
        q1(make_mlp<float>("q1", kF + kA, {kH, kH}, 1)),
        q2(make_mlp<float>("q2", kF + kA, {kH, kH}, 1)),
        tq1(make_mlp<float>("tq1", kF + kA, {kH, kH}, 1)),
        tq2(make_mlp<float>("tq2", kF + kA, {kH, kH}, 1)),
        actor(make_mlp<float>("actor", kF, {kH, kH}, 2 * kA)) {
    for (auto* n : {&enc, &q1, &q2, &tq1, &tq2, &actor}) n->init(rng);
    // Adam over encoder(+head), q1, q2, actor, as the reference.
    opt = std::make_unique<Adam<float>>(join(join(join(enc.params(), q1.params()), q2.params()), actor.params()));
    std::normal_distribution<float> n01;
    auto fill = [&](Matf& m, Eigen::Index r) {
      m.resize(r, kB);
      for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = n01(rng);
    };
    fill(x, enc.in_size());
    fill(xn, enc.in_size());
    fill(a, kA);
    fill(hm, kF);
    fill(hnm, kF);
    zero_grad(opt->params());
  }
  static ConvEncoderSpec spec(std::vector<int> strides) {
    ConvEncoderSpec s;
    s.input = {64, 64, 6};
    s.strides = std::move(strides);  // reference: 2,2,2,2; LaNE/DrQ: 2,1,1,1
    s.feature_dim = kF;
    s.layernorm = true;
    return s;
  }

  // One update; h, hn are the (online, next) features when cnn is false.
  void update(bool cnn) {
    const Matf* h = &hm;
    const Matf* hn = &hnm;
    if (cnn) {
      h = &enc.forward(x, ws_enc);
      hn = &enc.forward(xn, ws_encn);  // no_grad: never backpropagated
    }
    // target: y = min(tQ1, tQ2)(hn, tanh(mu(hn)))
    const Matf& on = actor.forward(*hn, ws_an);
    pn = on.topRows(kA).array().tanh();
    concat_features<float>(*hn, pn, in_t);
    y = tq1.forward(in_t, ws_t1).cwiseMin(tq2.forward(in_t, ws_t2));
    // critic loss lq = mean (Q1(h,a) - y)^2 + mean (Q2(h,a) - y)^2
    concat_features<float>(*h, a, in_q);
    mse(q1.forward(in_q, ws_q1a), y, &dq1a);
    mse(q2.forward(in_q, ws_q2a), y, &dq2a);
    // actor loss la = -mean min(Q1, Q2)(hd, tanh(mu(hd))), hd = h detached
    const Matf& o = actor.forward(*h, ws_a);
    pa = o.topRows(kA).array().tanh();
    concat_features<float>(*h, pa, in_p);
    const Matf& v1 = q1.forward(in_p, ws_q1p);
    const Matf& v2 = q2.forward(in_p, ws_q2p);
    dq1p.resize(1, kB);
    dq2p.resize(1, kB);
    for (int i = 0; i < kB; ++i) {
      const bool first = v1(0, i) <= v2(0, i);
      dq1p(0, i) = first ? -1.f / kB : 0.f;
      dq2p(0, i) = first ? 0.f : -1.f / kB;
    }
    // backward (gradients were zeroed by the previous step)
    const Matf* g1 = q1.backward(dq1a, ws_q1a, cnn);
    const Matf* g2 = q2.backward(dq2a, ws_q2a, cnn);
    if (cnn) dh = g1->topRows(kF) + g2->topRows(kF);
    const Matf* p1 = q1.backward(dq1p, ws_q1p, true);
    const Matf* p2 = q2.backward(dq2p, ws_q2p, true);
    dout.setZero(2 * kA, kB);
    dout.topRows(kA) = ((p1->bottomRows(kA) + p2->bottomRows(kA)).array() * (1.f - pa.array().square())).matrix();
    actor.backward(dout, ws_a, false);
    if (cnn) enc.backward(dh, ws_enc, false);
    opt->step(/*zero_grad=*/true);
  }

  Sequential<float> enc, q1, q2, tq1, tq2, actor;
  std::unique_ptr<Adam<float>> opt;
  Matf x, xn, a, hm, hnm, pn, pa, y, in_t, in_q, in_p, dq1a, dq2a, dq1p, dq2p, dh, dout;
  Ws ws_enc, ws_encn, ws_an, ws_t1, ws_t2, ws_q1a, ws_q2a, ws_a, ws_q1p, ws_q2p;
};

double time_ms(SacWork& w, bool cnn, int warmup, int iters) {
  for (int i = 0; i < warmup; ++i) w.update(cnn);
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < iters; ++i) w.update(cnn);
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / iters;
}

// Runs the PyTorch reference; returns name -> ms (empty on failure, with a note on stderr).
std::map<std::string, double> run_torch(const std::string& python, const std::string& script) {
  std::map<std::string, double> out;
  const std::string cmd = python + " '" + script + "' 2>&1";
  FILE* f = popen(cmd.c_str(), "r");
  if (!f) return out;
  char line[1024];
  const std::regex re(R"re("name": "torch_(\w+)", "value": ([0-9.eE+-]+))re");
  while (fgets(line, sizeof line, f)) {
    std::cmatch m;
    if (std::regex_search(line, m, re)) out[m[1].str()] = std::stod(m[2].str());
    else std::cerr << "torch: " << line;
  }
  pclose(f);
  return out;
}

// Each conv of lift's encoder (3x3, 32 filters, stride 2, batch 128) and the broadcast decoder's
// 32 x 32 Linear on 65,536 columns: forward and backward (dW, db and dx where the layer has an
// input gradient) on the direct kernels against im2col + GEMM / Eigen (the baseline), alternated
// over `rounds` so drift in the machine's speed hits both alike. Median of the rounds. Builds with
// the bf16 kernels also time them against the fp32 direct kernels.
void bench_kernels(int iters, int rounds) {
  struct Case {
    std::string name;
    std::unique_ptr<Layer<float>> layer;
    Eigen::Index cols;
    bool dx;
  };
  std::vector<Case> cases;
  for (ImageShape in : {ImageShape{64, 64, 6}, ImageShape{31, 31, 32}, ImageShape{15, 15, 32}, ImageShape{7, 7, 32}})
    cases.push_back({"conv_" + std::to_string(in.height) + "x" + std::to_string(in.width) + "x" + std::to_string(in.channels),
                     std::make_unique<Conv2d<float>>(in, 32, 3, 2, Padding::kValid), 128, in.channels != 6});
  cases.push_back({"linear_32x32_65536", std::make_unique<Linear<float>>(32, 32), 65536, true});
  std::mt19937 rng(3);
  for (auto& c : cases) {
    c.layer->init(rng);
    const Matf x = Matf::Random(c.layer->in_size(), c.cols), dy = Matf::Random(c.layer->out_size(), c.cols);
    Matf y, dx;
    Cache<float> cache;
    // modes: 0 im2col + GEMM (Eigen), 1 direct fp32, 2 direct bf16 (when the build and CPU have it)
    const bool bf16 = kernels::bf16::available();
    std::vector<double> t[3][2];  // [mode][forward, backward]
    for (int r = 0; r < rounds; ++r)
      for (int mode = 0; mode < (bf16 ? 3 : 2); ++mode) {
        kernels::set_direct_conv(mode > 0);
        kernels::set_bf16(mode == 2);
        for (int phase : {0, 1}) {
          const auto t0 = std::chrono::steady_clock::now();
          for (int i = 0; i < iters; ++i) {
            if (phase == 0) c.layer->forward(cmap(x), y, cache);
            else c.layer->backward(cmap(x), y, dy, c.dx ? &dx : nullptr, cache);
          }
          t[mode][phase].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count() / iters);
        }
      }
    kernels::set_direct_conv(true);
    kernels::set_bf16(false);
    auto median = [](std::vector<double> v) {
      std::sort(v.begin(), v.end());
      return v[v.size() / 2];
    };
    for (int phase : {0, 1}) {
      const double d = median(t[1][phase]), b = median(t[0][phase]);
      std::printf("{\"bench\": \"nn\", \"name\": \"%s_%s_ms\", \"value\": %.3f, \"unit\": \"ms\", \"baseline\": %.3f, "
                  "\"ratio\": %.2f, \"n\": %d, \"config\": \"direct kernels vs im2col + GEMM (Eigen), %d columns, %d threads, "
                  "median of %d alternated rounds\"}\n",
                  c.name.c_str(), phase ? "backward" : "forward", d, b, b / d, iters, int(c.cols), nn_threads(), rounds);
      if (bf16) {
        const double h = median(t[2][phase]);
        std::printf("{\"bench\": \"nn\", \"name\": \"%s_%s_bf16_ms\", \"value\": %.3f, \"unit\": \"ms\", \"baseline\": %.3f, "
                    "\"ratio\": %.2f, \"n\": %d, \"config\": \"bf16 direct kernels vs fp32 direct kernels (dW stays fp32), "
                    "%d columns, %d threads, median of %d alternated rounds\"}\n",
                    c.name.c_str(), phase ? "backward" : "forward", h, d, d / h, iters, int(c.cols), nn_threads(), rounds);
      }
      std::fflush(stdout);
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Times one SAC update (batch 128, hidden 1024) with and without the conv encoder", "lane-bench-nn"};
  int threads = 2, iters_mlp = 20, iters_cnn = 10, warmup = 3;
  std::string which = "all", torch_script, python = "/usr/bin/python3";
  app.add_option("--threads", threads, "Eigen/OpenMP threads (learner: 2)")->check(CLI::Range(1, 64));
  app.add_option("--iters-mlp", iters_mlp, "timed updates, MLP heads only")->check(CLI::Range(1, 100000));
  app.add_option("--iters-cnn", iters_cnn, "timed updates with the encoder")->check(CLI::Range(1, 100000));
  app.add_option("--warmup", warmup, "untimed updates before each figure")->check(CLI::Range(0, 1000));
  app.add_option("--which", which, "mlp, cnn, all, or kernels (each encoder conv and the decoder's 32x32 Linear, "
                 "direct kernels vs im2col + GEMM)")
      ->check(CLI::IsMember({"mlp", "cnn", "all", "kernels"}));
  app.add_option("--torch-reference", torch_script,
                 "run this PyTorch script (shared/reference/torch_sac.py) first; adds baseline and ratio");
  app.add_option("--python", python, "interpreter for --torch-reference");
  bool lane_encoder = false;
  app.add_flag("--lane-encoder", lane_encoder,
               "also time the LaNE/DrQ encoder (strides 2,1,1,1: 64->31->29->27->25) as sac_update_cnn_lane_ms");
  return lane::run_cli(app, argc, argv, [&] {
    std::map<std::string, double> torch;
    if (!torch_script.empty()) {
      torch = run_torch(python, torch_script);
      for (auto it = torch.rbegin(); it != torch.rend(); ++it)  // mlp first, as the script
        std::printf("{\"bench\": \"torch\", \"name\": \"torch_%s\", \"value\": %.2f, \"unit\": \"ms\"}\n", it->first.c_str(), it->second);
      std::fflush(stdout);
    }
    set_num_threads(threads);
    if (which == "kernels") {
      bench_kernels(5, 5);
      return 0;
    }
    std::mt19937 rng(0);
    SacWork work(rng, {2, 2, 2, 2});
    const std::string cfg = "{\\\"threads\\\": " + std::to_string(threads) + ", \\\"batch\\\": 128, \\\"hidden\\\": 1024}";
    for (const bool cnn : {false, true}) {
      if ((cnn && which == "mlp") || (!cnn && which == "cnn")) continue;
      const std::string name = cnn ? "sac_update_cnn_ms" : "sac_update_mlp_ms";
      const int n = cnn ? iters_cnn : iters_mlp;
      const double ms = time_ms(work, cnn, warmup, n);
      std::printf("{\"bench\": \"nn\", \"name\": \"%s\", \"value\": %.2f, \"unit\": \"ms\", \"n\": %d, \"config\": \"%s\"",
                  name.c_str(), ms, n, cfg.c_str());
      auto it = torch.find(cnn ? "sac_update_cnn_ms" : "sac_update_mlp_ms");
      if (it != torch.end()) std::printf(", \"baseline\": %.2f, \"ratio\": %.2f", it->second, it->second / ms);
      std::printf("}\n");
      std::fflush(stdout);
    }
    if (lane_encoder) {
      SacWork lane(rng, {2, 1, 1, 1});
      const double ms = time_ms(lane, true, warmup, iters_cnn);
      std::printf("{\"bench\": \"nn\", \"name\": \"sac_update_cnn_lane_ms\", \"value\": %.2f, \"unit\": \"ms\", "
                  "\"n\": %d, \"config\": \"%s\"}\n", ms, iters_cnn, cfg.c_str());
    }
    return 0;
  });
}
