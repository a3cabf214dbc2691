// The paper's check of its distance (LaNE appendix 7.1) on the point maze: train the embedder on
// random interactions, then compare latent and raw pixel distances with the true distance -
// Table 2 (three states a, b, c with true d(a, c) / d(a, b) = 3), Fig. 9 (the latent distance
// from every place to one fixed place, a heat map), and the rank correlation over probe pairs
// the tests use. `lane-embedder maze` and tests/embedder/test_point_maze.cc share it. One thread.
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "embedder/embedder.h"
#include "embedder/point_maze.h"

namespace lane::embedder {

struct MazeTrainOptions {
  bool room = true;          // the 7 x 7 room around a 3 x 3 block; false: the S-shaped corridor
  double radius = 0.45;      // the disk (cells)
  int interactions = 2400;   // random steps, in episodes of episode_steps from random free starts
  int episode_steps = 40;
  int train_steps = 2500;
  bool broadcast = true;     // the spatial broadcast decoder (2 x 64 per pixel); false: the paper's MLP
  uint32_t seed = 3;         // model seed
  uint32_t data_seed = 9;    // the interactions' and probes' seed
  bool progress = false;     // a live line on stderr while training
};

struct TrainedMaze {
  PointMaze maze;
  std::unique_ptr<Embedder> embedder;
  bool served = false;  // false: the collapse guard refused the model (no latent distance)
  std::mt19937 rng;     // data_seed's stream after the interactions (the probes come next)
};

// Trains on `interactions` random steps, one round of train_steps. Never throws on a refused model.
TrainedMaze train_maze(const MazeTrainOptions& o);

// Latent means (latent_dim, n) of the states' renders; raw pixel vectors in [0, 1] (3 H W, n).
nn::Matf maze_latents(TrainedMaze& t, const std::vector<MazeState>& states);
nn::Matf maze_pixels(const PointMaze& maze, const std::vector<MazeState>& states);

// Table 2's three states in the room's top corridor (or the corridor's top row): b one cell from
// a, c three cells, on a straight free line (true distance = geodesic = Euclidean, ratio 3).
struct MazeTriple {
  MazeState a, b, c;
};
MazeTriple table2_states(const TrainedMaze& t);

struct Table2Row {
  double ab = 0, ac = 0;
  double ratio() const { return ab > 0 ? ac / ab : 0; }
};
// L2 distances d(a, b), d(a, c) between the columns 0 (a), 1 (b), 2 (c) of x.
Table2Row table2_row(const nn::Matf& x);

// Spearman rank correlation of latent and pixel distances with the geodesic over the pairs of
// `probes` random free states, over all pairs and over pairs within 3 cells.
struct MazeScores {
  double latent = 0, pixels = 0, local_latent = 0, local_pixels = 0;
  double euclid = 0;        // the true Euclidean distance (a perfect position code) vs geodesic
  double latent_euclid = 0; // latent vs Euclidean position
  size_t pairs = 0, local_pairs = 0;
};
MazeScores maze_scores(TrainedMaze& t, int probes = 50);
double spearman(const std::vector<double>& a, const std::vector<double>& b);

// Fig. 9: three panels side by side - geodesic, latent and pixel distance from `from` to the
// centre of every free quarter cell (each panel scaled to its own maximum, dark blue near, yellow
// far; walls grey; `from` marked) - written as a PNG. Throws std::runtime_error if it cannot write.
void write_distance_map(TrainedMaze& t, const MazeState& from, const std::string& png_path);

}  // namespace lane::embedder
