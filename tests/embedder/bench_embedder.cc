// lane-bench-embedder: relabel_100k_s (recompute latents + nearest demo + bonuses for 100k cached
// transitions and 5 demos of 40 steps, default pixel features and model) and train_step_ms (one
// Adam step of the full loss, batch 128; and with the broadcast decoder, against it) and
// onnx_features_ms_per_record (the onnx feature path with a conv stack of known FLOPs, against the
// pixels extractor). One JSON object per figure per line.
#include <chrono>
#include <cstdio>
#include <random>
#include <utility>

#include "core/cli.h"
#include "core/nn/conv_kernels.h"
#include "core/nn/optim.h"
#include "embedder/embedder.h"
#include "embedder/embedder_config.h"
#include "embedder/features.h"
#include "tests/embedder/onnx_writer.h"

using namespace lane;
using namespace lane::embedder;

int main(int argc, char** argv) {
  CLI::App app{"lane-bench-embedder: relabel and training-step timings"};
  int n = 100000, threads = 2, steps = 30;
  app.add_option("--transitions", n, "cached transitions");
  app.add_option("--threads", threads, "numeric threads");
  app.add_option("--train-steps", steps, "training steps timed");
  bool bf16 = false;
  app.add_flag("--bf16", bf16, "bfloat16 conv kernels (embedder.bf16)");
  return run_cli(app, argc, argv, [&]() -> int {
    nn::set_num_threads(threads);
    if (bf16 && !nn::kernels::set_bf16(true)) {
      std::fprintf(stderr, "lane-bench-embedder: --bf16: this build or CPU has no AVX-512 BF16 kernels\n");
      return 2;
    }
    EmbedderConfig ec;  // defaults: pixels (2 cameras, 16 px: 1536 dims), 3 x 256 hidden, 16-d latent
    EmbedderOptions o = to_options(ec);
    o.aug_views = 0;  // relabel reads only the unaugmented view; keeps the 100k fill fast
    Embedder e(o);
    std::mt19937 rng(1);
    std::uniform_int_distribution<int> px(0, 255);
    const int h = 64, w = 64, ib = 2 * h * w * 3;
    std::vector<uint8_t> img(static_cast<size_t>(ib), uint8_t(0));
    float a[7] = {0, 0, 0, 0, 0, 0, 0};
    auto add = [&](int actor, int64_t ep, int step, bool demo, bool term) {
      for (int i = 0; i < ib; i += 97) img[size_t(i)] = uint8_t(px(rng));
      e.add_record({actor, ep, step}, {2, h, w, img.data(), nullptr, 0}, a, 7, demo, term, !demo);
    };
    for (int d = 0; d < 5; ++d)
      for (int t = 0; t <= 40; ++t) add(-1, d, t, true, t == 40);
    for (int ep = 0; int64_t(e.cache().n_transitions()) < n + 200; ++ep)
      for (int t = 0; t <= 40 && int64_t(e.cache().n_transitions()) < n + 200; ++t) add(0, ep, t, false, false);
    e.restore(1, 0);  // treat the initial model as trained
    auto t0 = std::chrono::steady_clock::now();
    const auto b = e.relabel();
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("{\"bench\": \"embedder\", \"name\": \"relabel_100k_s\", \"value\": %.4f, \"unit\": \"s\", "
                "\"baseline\": 2.0, \"ratio\": %.3f, \"n\": %zu, \"config\": \"pixels 1536-d, 3x256, 5 demos x 40, "
                "%d threads\"}\n",
                s, s / 2.0, b.size(), threads);
    // One training step of the default model, then of the same model with the broadcast decoder
    // (embedder.decoder=broadcast, 2 x 32 per-pixel MLP) against it.
    auto time_steps = [&](Embedder& emb, const EmbedderOptions& opt) {
      Trainer tr(emb.model(), opt.train, 3);
      tr.begin_round();
      tr.step(emb.cache());  // warm-up (allocation)
      const auto s0 = std::chrono::steady_clock::now();
      int done = 0;
      for (int i = 0; i < steps && tr.step(emb.cache()); ++i) ++done;
      const double per = std::chrono::duration<double>(std::chrono::steady_clock::now() - s0).count() / std::max(1, done);
      return std::make_pair(1e3 * per, done);
    };
    const auto [ms, done] = time_steps(e, o);
    std::printf("{\"bench\": \"embedder\", \"name\": \"train_step_ms\", \"value\": %.3f, \"unit\": \"ms\", \"n\": %d, "
                "\"config\": \"batch 128, pixels 1536-d, 3x256, %d threads\"}\n",
                ms, done, threads);
    EmbedderConfig bc = ec;
    bc.decoder = "broadcast";
    EmbedderOptions bo = to_options(bc);
    bo.aug_views = 0;
    Embedder eb(bo);
    for (int ep = 0; ep < 25; ++ep) {
      for (int t = 0; t <= 40; ++t) {
        for (int i = 0; i < ib; i += 97) img[size_t(i)] = uint8_t(px(rng));
        eb.add_record({0, ep, t}, {2, h, w, img.data(), nullptr, 0}, a, 7, false, false, true);
      }
    }
    const auto [bms, bdone] = time_steps(eb, bo);
    std::printf("{\"bench\": \"embedder\", \"name\": \"train_step_ms_broadcast\", \"value\": %.3f, \"unit\": \"ms\", "
                "\"baseline\": %.3f, \"ratio\": %.3f, \"n\": %d, \"config\": \"batch 128, pixels 1536-d, broadcast "
                "decoder 2x32 per pixel (baseline: the MLP decoder above), %d threads\"}\n",
                bms, ms, bms / ms, bdone, threads);
    // Bring-your-own features: the cost per record of the onnx path (both cameras, 64 px resized
    // to 224, ImageNet normalisation, OpenCV DNN) with a conv stack of known size, against the
    // pixels extractor on the same observation. Scale by a model's FLOPs (DINOv2 ViT-S/14 at 224:
    // ~4.6 GFLOP per camera) to estimate its cost.
    {
      const std::string path = "/tmp/lane_bench_features.onnx";
      std::vector<testing::ConvLayer> layers;
      int in = 3, side = 224;
      double flops = 0;
      for (int out : {32, 64, 128, 256}) {
        testing::ConvLayer l;
        l.out = out, l.k = 3, l.stride = 2;
        for (int i = 0; i < out * in * 9; ++i) l.w.push_back(float(px(rng)) / 255.f / float(in * 9));
        l.b.assign(size_t(out), 0.f);
        side = (side - 3) / 2 + 1;
        flops += 2.0 * out * in * 9 * side * side;
        layers.push_back(std::move(l));
        in = out;
      }
      testing::write_conv_onnx(path, 224, layers);
      auto time_features = [&](FeatureSpec fs, int reps) {
        auto fx = make_feature_extractor(fs);
        std::vector<float> f(size_t(fx->dim()));
        fx->extract({2, h, w, img.data(), nullptr, 0}, nullptr, f.data());  // warm-up
        const auto s0 = std::chrono::steady_clock::now();
        for (int i = 0; i < reps; ++i) fx->extract({2, h, w, img.data(), nullptr, 0}, nullptr, f.data());
        return 1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - s0).count() / reps;
      };
      FeatureSpec ps = o.features;
      ps.aug_pad = 0;
      FeatureSpec os = ps;
      os.kind = "onnx", os.onnx_path = path, os.onnx_input = 224, os.onnx_imagenet_norm = true;
      const double pms = time_features(ps, 2000), oms = time_features(os, 20);
      std::printf("{\"bench\": \"embedder\", \"name\": \"onnx_features_ms_per_record\", \"value\": %.3f, "
                  "\"unit\": \"ms\", \"baseline\": %.4f, \"ratio\": %.1f, \"gflop_per_record\": %.3f, "
                  "\"gflop_per_s\": %.2f, \"config\": \"2 cameras 64 px -> 224, conv 3x3/2 x4 (32-64-128-256) + GAP, "
                  "OpenCV DNN; baseline: pixels features\"}\n",
                  oms, pms, oms / pms, 2 * flops / 1e9, 2 * flops / 1e9 / (oms / 1e3));
      std::remove(path.c_str());
    }
    return 0;
  });
}
