// A point-mass maze (walled 2-D grid, top-down RGB render with OpenCV drawing): the cheap world in
// which the learned latent distance is checked against the true geodesic distance. Lives in the
// embedder (not the sim library) on purpose: it exists to test and demonstrate the embedding.
// Immutable after construction; all methods are const and thread-safe.
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace lane::embedder {

struct MazeState {
  double x = 0, y = 0;  // position in cell units, (0, 0) = top-left corner of the map
};

class PointMaze {
 public:
  // layout: rows of '#' (wall) and '.' (free); default: an S-shaped corridor of 7 x 7 cells.
  explicit PointMaze(std::vector<std::string> layout = default_layout(), int px_per_cell = 6,
                     double radius = 0.3, double max_step = 0.3);
  static std::vector<std::string> default_layout();
  // A 7 x 7 room around a 3 x 3 wall block: a 2-D free space (the corridor above is a 1-D track).
  static std::vector<std::string> room_layout();

  int rows() const { return int(layout_.size()); }
  int cols() const { return int(layout_[0].size()); }
  int height_px() const { return rows() * px_; }
  int width_px() const { return cols() * px_; }
  double max_step() const { return max_step_; }

  // The disk of the point mass at (x, y) touches no wall.
  bool is_free(const MazeState& s) const;
  MazeState sample_free(std::mt19937& rng) const;
  // Action (ax, ay) in [-1, 1]^2 moves by max_step * a, in sub-steps that stop at walls.
  MazeState step(const MazeState& s, double ax, double ay) const;
  // HWC uint8 RGB, height_px x width_px: light floor, dark walls, red disk.
  void render(const MazeState& s, std::vector<uint8_t>& rgb) const;
  // Shortest free-space path length from a to each target (8-connected grid of `res` cells per
  // unit, Dijkstra); the true geodesic distance up to the grid resolution.
  std::vector<double> geodesic_from(const MazeState& a, const std::vector<MazeState>& targets, int res = 10) const;

 private:
  bool wall(int r, int c) const;
  std::vector<std::string> layout_;
  int px_;
  double radius_, max_step_;
};

}  // namespace lane::embedder
