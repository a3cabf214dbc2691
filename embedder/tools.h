// The offline tools of `lane-embedder`: load a checkpointed model, embed observations (PNG files,
// point-maze states, RecordDb records), pairwise distances and the 2-D PCA plot of demo and
// episode latents (paper Fig. 11). Owns what it loads; one thread.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "embedder/features.h"
#include "embedder/model.h"
#include "embedder/point_maze.h"

namespace lane::embedder {

struct LoadedModel {
  ModelSpec spec;
  FeatureSpec features;
  int64_t version = 0;
  std::unique_ptr<EmbedModel<float>> model;
  std::unique_ptr<FeatureExtractor> extractor;
  // Latent means of feature columns w (feature_dim, n).
  nn::Matf embed(const nn::Matf& w) const;
};

// Newest checkpoint of an embedder db. Throws ConfigError when there is none.
LoadedModel load_model(const std::string& db_path);

// One observation per PNG: the cameras side by side (width = cameras x camera width).
// Throws FeatureError on an unreadable file or a width not divisible by the camera count.
std::vector<float> png_features(const LoadedModel& m, const std::string& path);
// Point-maze state rendered with the default maze (a one-camera pixels model).
std::vector<float> maze_features(const LoadedModel& m, const PointMaze& maze, const MazeState& s);

// Plain Euclidean distances between the columns of z (Eq. 10).
nn::Matf pairwise_distances(const nn::Matf& z);

// Projects latents onto their first two principal components and draws them: demos coloured
// by progress t/T (blue -> red, lines along each demo), other episodes grey. Writes a PNG.
void write_projection_png(const std::string& path, const nn::Matf& demo_z, const std::vector<float>& demo_progress,
                          const std::vector<int>& demo_id, const nn::Matf& other_z, int size = 640);

}  // namespace lane::embedder
