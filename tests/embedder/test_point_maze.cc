// The point maze, and the acceptance check: after training on random interactions, the
// latent distance orders states by true geodesic distance far better than raw pixel distance.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <random>

#include "embedder/maze_check.h"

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

// Trains as lane-embedder maze does (60 episodes of 40 random steps, `steps` training steps),
// prints the scores and Table 2's row, and returns them.
struct MazeResult {
  MazeScores scores;
  Table2Row latent, pixels;
};
MazeResult train_and_score(bool room, bool broadcast, int steps, uint32_t seed) {
  MazeTrainOptions o;
  o.room = room;
  o.broadcast = broadcast;
  o.train_steps = steps;
  o.seed = seed;
  TrainedMaze t = train_maze(o);
  EXPECT_TRUE(t.served) << "the trained model was refused (collapsed)";
  if (!t.served) return {};
  const auto& st = t.embedder->status();
  std::printf("point maze training: recon_mse %.5f kl %.2f dynamics %.2f\n", st.loss.recon_mse, st.loss.kl_prior,
              st.loss.dynamics);
  MazeResult r;
  r.scores = maze_scores(t);
  const MazeScores& m = r.scores;
  std::printf("point maze: spearman(euclidean position, geodesic) = %.3f; spearman(latent, euclidean) = %.3f\n",
              m.euclid, m.latent_euclid);
  std::printf("point maze: spearman(latent, geodesic) = %.3f, spearman(pixels, geodesic) = %.3f, ratio %.2f "
              "(all %zu pairs); within 3 cells (%zu pairs): %.3f vs %.3f\n",
              m.latent, m.pixels, m.latent / std::max(1e-3, m.pixels), m.pairs, m.local_pairs, m.local_latent,
              m.local_pixels);
  const MazeTriple abc = table2_states(t);
  const std::vector<MazeState> three{abc.a, abc.b, abc.c};
  r.latent = table2_row(maze_latents(t, three));
  r.pixels = table2_row(maze_pixels(t.maze, three));
  std::printf("point maze Table 2: latent d(a,b) %.3f d(a,c) %.3f ratio %.2f; pixels %.3f %.3f ratio %.2f (truth 3)\n",
              r.latent.ab, r.latent.ac, r.latent.ratio(), r.pixels.ab, r.pixels.ac, r.pixels.ratio());
  return r;
}

// The acceptance check, with the broadcast decoder (docs/EMBEDDER.md): in the room the
// latent orders states by geodesic distance ~3x better than raw pixels (seed 3 at 2,500 steps:
// 0.70 vs 0.24, 0.92 at 5,000; other model seeds in docs/EMBEDDER.md); the paper's MLP decoder
// there is mostly refused as collapsed. 2,500 steps (~7 min here) keep the suite in its budget.
// The same model gives Table 2's ratio d(a,c)/d(a,b) (truth 3) nearer the truth than pixels, not
// the paper's 2.935: that takes the paper's training length (`lane-embedder maze`, 10,000 steps:
// 2.55-2.90 on seeds 1-3, docs/EMBEDDER.md), too long for the suite.
TEST(PointMaze, LatentDistanceOrdersByGeodesicFarBetterThanPixels) {
  const MazeResult r = train_and_score(true, true, 2500, 3);
  EXPECT_GT(r.scores.latent, 2.0 * r.scores.pixels);
  EXPECT_GT(r.scores.local_latent, 0.5);
  EXPECT_NEAR(r.pixels.ratio(), 1.0, 0.05) << "the disks of b and c do not overlap a's: pixels cannot tell them";
  EXPECT_GT(r.latent.ratio(), r.pixels.ratio() + 0.25);  // 2.07 vs 1.03 measured (docs/EMBEDDER.md)
}

// The paper's MLP decoder on the S-shaped corridor: better than pixels, not far better (ratio
// 1.1-1.4 over seeds; docs/EMBEDDER.md).
TEST(PointMaze, MlpDecoderOnTheCorridorBeatsPixels) {
  const MazeResult r = train_and_score(false, false, 2500, 3);
  EXPECT_GT(r.scores.latent, r.scores.pixels);
  EXPECT_GT(r.scores.local_latent, 0.5);
}

}  // namespace
}  // namespace lane::embedder
