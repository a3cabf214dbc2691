// The point maze, and the acceptance check: after training on random interactions, the
// latent distance orders states by true geodesic distance far better than raw pixel distance.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <random>

#include "embedder/embedder.h"
#include "embedder/point_maze.h"

namespace lane::embedder {
namespace {

TEST(PointMaze, WallsBlockAndGeodesicGoesAround) {
  PointMaze m;
  EXPECT_TRUE(m.is_free({1.5, 1.5}));
  EXPECT_FALSE(m.is_free({1.5, 2.5}));  // wall row 2
  // Moving down from the top corridor is blocked by the wall.
  const MazeState s = m.step({1.5, 1.5}, 0, 1);
  EXPECT_LT(s.y, 1.75);
  EXPECT_NEAR(m.step({1.5, 1.5}, 1, 0).x, 1.8, 1e-9);
  // (1.5,1.5) -> (1.5,3.5): Euclidean 2, geodesic around the wall: 4 + 2 + 4 = 10 (grid ~).
  auto g = m.geodesic_from({1.5, 1.5}, {{1.5, 3.5}, {2.5, 1.5}});
  EXPECT_NEAR(g[0], 10.0, 0.5);
  EXPECT_NEAR(g[1], 1.0, 0.05);
  std::vector<uint8_t> img;
  m.render({1.5, 1.5}, img);
  ASSERT_EQ(img.size(), size_t(m.height_px() * m.width_px() * 3));
  const size_t centre = (size_t(9) * m.width_px() + 9) * 3;
  EXPECT_GT(img[centre], 150);     // red disk
  EXPECT_LT(img[centre + 1], 100);
}

// Spearman rank correlation.
double spearman(const std::vector<double>& a, const std::vector<double>& b) {
  auto ranks = [](const std::vector<double>& v) {
    std::vector<size_t> idx(v.size());
    std::iota(idx.begin(), idx.end(), 0);
    std::sort(idx.begin(), idx.end(), [&](size_t i, size_t j) { return v[i] < v[j]; });
    std::vector<double> r(v.size());
    for (size_t i = 0; i < idx.size();) {
      size_t j = i;
      while (j + 1 < idx.size() && v[idx[j + 1]] == v[idx[i]]) ++j;
      for (size_t k = i; k <= j; ++k) r[idx[k]] = 0.5 * double(i + j);
      i = j + 1;
    }
    return r;
  };
  const auto ra = ranks(a), rb = ranks(b);
  const double ma = std::accumulate(ra.begin(), ra.end(), 0.0) / ra.size();
  const double mb = std::accumulate(rb.begin(), rb.end(), 0.0) / rb.size();
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < ra.size(); ++i) {
    sab += (ra[i] - ma) * (rb[i] - mb);
    saa += (ra[i] - ma) * (ra[i] - ma);
    sbb += (rb[i] - mb) * (rb[i] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

struct MazeScores {
  double latent = 0, pixels = 0;              // Spearman with the geodesic distance, all probe pairs
  double local_latent = 0, local_pixels = 0;  // pairs within 3 cells of geodesic distance
};

// Trains the embedder on random interactions in `maze` (60 episodes of 40 steps from random free
// starts, `steps` training steps), then scores latent and raw pixel distances of 50 probe states against
// the true geodesic distance. broadcast: the spatial broadcast decoder (2 x 64 per pixel).
MazeScores train_and_score(const PointMaze& maze, bool broadcast, int steps, uint32_t seed) {
  EmbedderOptions o;
  o.features.cameras = 1;
  o.features.pixel_size = maze.height_px() / 2;  // corridor 21 x 21 x 3 = 1323 dims, room 27 x 27 x 3
  o.features.aug_pad = 0;
  o.aug_views = 0;
  o.model.action_dim = 2;
  o.model.hidden = {128, 128};
  if (broadcast) {
    o.model.decoder_grid = {1, o.features.pixel_size, o.features.pixel_size, 3};
    o.model.broadcast_hidden = {64, 64};
  }
  o.train.batch = 64;
  o.train.max_iters = steps;
  o.train.lr = 2e-3;
  o.model.recon_std = 0.05;
  o.train.min_iters = steps;  // no early stop: a fixed budget
  o.embed_every = 1;
  o.seed = seed;
  Embedder e(o);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> ua(-1, 1);
  std::vector<uint8_t> img;
  for (int ep = 0; ep < 60; ++ep) {
    MazeState s = maze.sample_free(rng);
    for (int t = 0; t <= 40; ++t) {
      float a[2] = {float(ua(rng)), float(ua(rng))};
      if (t > 0) s = maze.step(s, a[0], a[1]);
      maze.render(s, img);
      ObservationView v{1, maze.height_px(), maze.width_px(), img.data(), nullptr, 0};
      e.add_record({0, ep, t}, v, a, 2, false, false, true);
    }
  }
  while (!e.work(500)) {
  }
  EXPECT_EQ(e.status().model_version, 1) << "the trained model was refused (collapsed)";
  if (e.status().model_version != 1) return {};
  std::printf("point maze training: recon_mse %.5f kl %.2f dynamics %.2f\n", e.status().loss.recon_mse,
              e.status().loss.kl_prior, e.status().loss.dynamics);
  // Probe states: pairwise latent, pixel and geodesic distances.
  std::vector<MazeState> probe;
  for (int i = 0; i < 50; ++i) probe.push_back(maze.sample_free(rng));
  nn::Matf w(e.feature_dim(), Eigen::Index(probe.size())), mu;
  std::vector<std::vector<uint8_t>> imgs(probe.size());
  for (size_t i = 0; i < probe.size(); ++i) {
    maze.render(probe[i], imgs[i]);
    ObservationView v{1, maze.height_px(), maze.width_px(), imgs[i].data(), nullptr, 0};
    e.extractor().extract(v, nullptr, w.col(Eigen::Index(i)).data());
  }
  EmbedModel<float>::EncodeWorkspace ws;
  e.model().encode_mean(nn::cmap(w), mu, ws);
  std::vector<double> dl, dp, dg, de;
  for (size_t i = 0; i < probe.size(); ++i) {
    const auto g = maze.geodesic_from(probe[i], probe);
    for (size_t j = i + 1; j < probe.size(); ++j) {
      dg.push_back(g[j]);
      de.push_back(std::hypot(probe[i].x - probe[j].x, probe[i].y - probe[j].y));
      dl.push_back((mu.col(Eigen::Index(i)) - mu.col(Eigen::Index(j))).norm());
      double p = 0;
      for (size_t k = 0; k < imgs[i].size(); ++k) p += std::pow(double(imgs[i][k]) - imgs[j][k], 2);
      dp.push_back(std::sqrt(p));
    }
  }
  MazeScores r;
  r.latent = spearman(dl, dg);
  r.pixels = spearman(dp, dg);
  // References: the true positions' Euclidean distance (what a perfect position code gives), and
  // how close the latent is to such a code.
  std::printf("point maze: spearman(euclidean position, geodesic) = %.3f; spearman(latent, euclidean) = %.3f\n",
              spearman(de, dg), spearman(dl, de));
  // Local ordering: the neighbourhood where the nearest-demo search and epsilon act; pixel
  // distance saturates once the disks stop overlapping.
  std::vector<double> ll, lp, lg;
  for (size_t i = 0; i < dg.size(); ++i)
    if (dg[i] < 3.0) {
      ll.push_back(dl[i]);
      lp.push_back(dp[i]);
      lg.push_back(dg[i]);
    }
  r.local_latent = spearman(ll, lg);
  r.local_pixels = spearman(lp, lg);
  std::printf("point maze: spearman(latent, geodesic) = %.3f, spearman(pixels, geodesic) = %.3f, ratio %.2f "
              "(all %zu pairs); within 3 cells (%zu pairs): %.3f vs %.3f\n",
              r.latent, r.pixels, r.latent / std::max(1e-3, r.pixels), dg.size(), lg.size(), r.local_latent,
              r.local_pixels);
  return r;
}

// The acceptance check, with the broadcast decoder (docs/EMBEDDER.md): in the room the
// latent orders states by geodesic distance ~3x better than raw pixels (seed 3 at 2,500 steps:
// 0.70 vs 0.24, 0.92 at 5,000; other model seeds in docs/EMBEDDER.md); the paper's MLP decoder
// there is mostly refused as collapsed. 2,500 steps (~7 min here) keep the suite in its budget.
TEST(PointMaze, LatentDistanceOrdersByGeodesicFarBetterThanPixels) {
  const MazeScores r = train_and_score(PointMaze(PointMaze::room_layout(), 6, 0.45), true, 2500, 3);
  EXPECT_GT(r.latent, 2.0 * r.pixels);
  EXPECT_GT(r.local_latent, 0.5);
}

// The paper's MLP decoder on the S-shaped corridor: better than pixels, not far better (ratio
// 1.1-1.4 over seeds; docs/EMBEDDER.md).
TEST(PointMaze, MlpDecoderOnTheCorridorBeatsPixels) {
  const MazeScores r = train_and_score(PointMaze(PointMaze::default_layout(), 6, 0.45), false, 2500, 3);
  EXPECT_GT(r.latent, r.pixels);
  EXPECT_GT(r.local_latent, 0.5);
}

}  // namespace
}  // namespace lane::embedder
