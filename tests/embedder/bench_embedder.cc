// lane-bench-embedder: relabel_100k_s (recompute latents + nearest demo + bonuses for 100k cached
// transitions and 5 demos of 40 steps, default pixel features and model) and train_step_ms (one
// Adam step of the full loss, batch 128; and with the broadcast decoder, against it). One JSON
// object per figure per line.
#include <chrono>
#include <cstdio>
#include <random>
#include <utility>

#include "core/cli.h"
#include "core/nn/optim.h"
#include "embedder/embedder.h"
#include "embedder/embedder_config.h"

using namespace lane;
using namespace lane::embedder;

int main(int argc, char** argv) {
  CLI::App app{"lane-bench-embedder: relabel and training-step timings"};
  int n = 100000, threads = 2, steps = 30;
  app.add_option("--transitions", n, "cached transitions");
  app.add_option("--threads", threads, "numeric threads");
  app.add_option("--train-steps", steps, "training steps timed");
  return run_cli(app, argc, argv, [&]() -> int {
    nn::set_num_threads(threads);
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
    return 0;
  });
}
