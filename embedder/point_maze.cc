#include "embedder/point_maze.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <stdexcept>

namespace lane::embedder {

std::vector<std::string> PointMaze::default_layout() {
  return {"#######",  //
          "#.....#",  //
          "#####.#",  //
          "#.....#",  //
          "#.#####",  //
          "#.....#",  //
          "#######"};
}

std::vector<std::string> PointMaze::room_layout() {
  return {"#########",  //
          "#.......#",  //
          "#.......#",  //
          "#..###..#",  //
          "#..###..#",  //
          "#..###..#",  //
          "#.......#",  //
          "#.......#",  //
          "#########"};
}

PointMaze::PointMaze(std::vector<std::string> layout, int px_per_cell, double radius, double max_step)
    : layout_(std::move(layout)), px_(px_per_cell), radius_(radius), max_step_(max_step) {
  if (layout_.empty() || layout_[0].empty()) throw std::invalid_argument("PointMaze: empty layout");
  for (auto& r : layout_)
    if (r.size() != layout_[0].size()) throw std::invalid_argument("PointMaze: ragged layout");
}

bool PointMaze::wall(int r, int c) const {
  if (r < 0 || c < 0 || r >= rows() || c >= cols()) return true;
  return layout_[size_t(r)][size_t(c)] == '#';
}

bool PointMaze::is_free(const MazeState& s) const {
  const int r0 = int(std::floor(s.y - radius_)), r1 = int(std::floor(s.y + radius_));
  const int c0 = int(std::floor(s.x - radius_)), c1 = int(std::floor(s.x + radius_));
  for (int r = r0; r <= r1; ++r)
    for (int c = c0; c <= c1; ++c) {
      if (!wall(r, c)) continue;
      // Distance from the disk centre to the wall cell (an axis-aligned unit box).
      const double dx = std::max({double(c) - s.x, 0.0, s.x - double(c + 1)});
      const double dy = std::max({double(r) - s.y, 0.0, s.y - double(r + 1)});
      if (dx * dx + dy * dy < radius_ * radius_) return false;
    }
  return true;
}

MazeState PointMaze::sample_free(std::mt19937& rng) const {
  std::uniform_real_distribution<double> ux(0, cols()), uy(0, rows());
  for (;;) {
    MazeState s{ux(rng), uy(rng)};
    if (is_free(s)) return s;
  }
}

MazeState PointMaze::step(const MazeState& s, double ax, double ay) const {
  ax = std::clamp(ax, -1.0, 1.0);
  ay = std::clamp(ay, -1.0, 1.0);
  constexpr int kSub = 8;
  MazeState p = s;
  for (int i = 0; i < kSub; ++i) {
    MazeState q{p.x + ax * max_step_ / kSub, p.y};
    if (is_free(q)) p = q;
    q = {p.x, p.y + ay * max_step_ / kSub};
    if (is_free(q)) p = q;
  }
  return p;
}

void PointMaze::render(const MazeState& s, std::vector<uint8_t>& rgb) const {
  rgb.assign(size_t(height_px()) * width_px() * 3, 0);
  cv::Mat img(height_px(), width_px(), CV_8UC3, rgb.data());
  img.setTo(cv::Scalar(225, 225, 215));
  for (int r = 0; r < rows(); ++r)
    for (int c = 0; c < cols(); ++c)
      if (wall(r, c)) cv::rectangle(img, cv::Rect(c * px_, r * px_, px_, px_), cv::Scalar(40, 50, 60), cv::FILLED);
  // Sub-pixel disk (shift 4 bits) so that small moves change the image.
  constexpr int kShift = 4;
  const cv::Point centre(int(std::lround(s.x * px_ * (1 << kShift))), int(std::lround(s.y * px_ * (1 << kShift))));
  cv::circle(img, centre, int(std::lround(radius_ * px_ * (1 << kShift))), cv::Scalar(220, 30, 30), cv::FILLED,
             cv::LINE_AA, kShift);
}

std::vector<double> PointMaze::geodesic_from(const MazeState& a, const std::vector<MazeState>& targets,
                                             int res) const {
  const int h = rows() * res, w = cols() * res;
  auto node_free = [&](int i, int j) { return is_free({(j + 0.5) / res, (i + 0.5) / res}); };
  std::vector<char> ok(size_t(h) * w);
  for (int i = 0; i < h; ++i)
    for (int j = 0; j < w; ++j) ok[size_t(i) * w + j] = node_free(i, j);
  // Nearest free node of a continuous state.
  auto snap = [&](const MazeState& s) {
    int bi = -1;
    double bd = 1e18;
    const int ci = int(s.y * res), cj = int(s.x * res);
    for (int i = std::max(0, ci - res); i < std::min(h, ci + res + 1); ++i)
      for (int j = std::max(0, cj - res); j < std::min(w, cj + res + 1); ++j) {
        if (!ok[size_t(i) * w + j]) continue;
        const double dx = (j + 0.5) / res - s.x, dy = (i + 0.5) / res - s.y, d = dx * dx + dy * dy;
        if (d < bd) {
          bd = d;
          bi = i * w + j;
        }
      }
    return bi;
  };
  std::vector<double> dist(size_t(h) * w, std::numeric_limits<double>::infinity());
  const int src = snap(a);
  if (src < 0) throw std::invalid_argument("PointMaze::geodesic_from: start is not in free space");
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> pq;
  dist[size_t(src)] = 0;
  pq.push({0, src});
  const double diag = std::sqrt(2.0) / res, straight = 1.0 / res;
  while (!pq.empty()) {
    auto [d, u] = pq.top();
    pq.pop();
    if (d > dist[size_t(u)]) continue;
    const int ui = u / w, uj = u % w;
    for (int di = -1; di <= 1; ++di)
      for (int dj = -1; dj <= 1; ++dj) {
        if (!di && !dj) continue;
        const int vi = ui + di, vj = uj + dj;
        if (vi < 0 || vj < 0 || vi >= h || vj >= w || !ok[size_t(vi) * w + vj]) continue;
        if (di && dj && (!ok[size_t(ui) * w + vj] || !ok[size_t(vi) * w + uj])) continue;  // no corner cutting
        const double nd = d + (di && dj ? diag : straight);
        if (nd < dist[size_t(vi) * w + vj]) {
          dist[size_t(vi) * w + vj] = nd;
          pq.push({nd, vi * w + vj});
        }
      }
  }
  std::vector<double> out;
  for (const auto& t : targets) {
    const int n = snap(t);
    out.push_back(n < 0 ? std::numeric_limits<double>::infinity() : dist[size_t(n)]);
  }
  return out;
}

}  // namespace lane::embedder
