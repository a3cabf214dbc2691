#include "embedder/maze_check.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <stdexcept>

namespace lane::embedder {
namespace {

ObservationView view_of(const PointMaze& maze, const std::vector<uint8_t>& img) {
  return ObservationView{1, maze.height_px(), maze.width_px(), img.data(), nullptr, 0};
}

}  // namespace

TrainedMaze train_maze(const MazeTrainOptions& o) {
  TrainedMaze t{PointMaze(o.room ? PointMaze::room_layout() : PointMaze::default_layout(), 6, o.radius), nullptr,
                false, std::mt19937(o.data_seed)};
  const PointMaze& maze = t.maze;
  EmbedderOptions e;
  e.features.cameras = 1;
  e.features.pixel_size = maze.height_px() / 2;  // corridor 21 x 21 x 3 = 1323 dims, room 27 x 27 x 3
  e.features.aug_pad = 0;
  e.aug_views = 0;
  e.model.action_dim = 2;
  e.model.hidden = {128, 128};
  if (o.broadcast) {
    e.model.decoder_grid = {1, e.features.pixel_size, e.features.pixel_size, 3};
    e.model.broadcast_hidden = {64, 64};
  }
  e.train.batch = 64;
  e.train.max_iters = o.train_steps;
  e.train.min_iters = o.train_steps;  // no early stop: a fixed budget
  e.train.lr = 2e-3;
  e.model.recon_std = 0.05;
  e.embed_every = 1;
  e.seed = o.seed;
  t.embedder = std::make_unique<Embedder>(e);
  std::uniform_real_distribution<double> ua(-1, 1);
  std::vector<uint8_t> img;
  const int episodes = std::max(1, o.interactions / std::max(1, o.episode_steps));
  for (int ep = 0; ep < episodes; ++ep) {
    MazeState s = maze.sample_free(t.rng);
    for (int k = 0; k <= o.episode_steps; ++k) {
      float a[2] = {float(ua(t.rng)), float(ua(t.rng))};
      if (k > 0) s = maze.step(s, a[0], a[1]);
      maze.render(s, img);
      t.embedder->add_record({0, ep, k}, view_of(maze, img), a, 2, false, false, true);
    }
  }
  for (int done = 500; !t.embedder->work(500); done += 500)
    if (o.progress) std::fprintf(stderr, "\rmaze: model seed %u, %d / %d training steps", o.seed, std::min(done, o.train_steps), o.train_steps);
  if (o.progress) std::fprintf(stderr, "\n");
  t.served = t.embedder->status().model_version == 1;
  return t;
}

nn::Matf maze_pixels(const PointMaze& maze, const std::vector<MazeState>& states) {
  nn::Matf x(Eigen::Index(maze.height_px()) * maze.width_px() * 3, Eigen::Index(states.size()));
  std::vector<uint8_t> img;
  for (size_t i = 0; i < states.size(); ++i) {
    maze.render(states[i], img);
    for (size_t k = 0; k < img.size(); ++k) x(Eigen::Index(k), Eigen::Index(i)) = float(img[k]) / 255.f;
  }
  return x;
}

nn::Matf maze_latents(TrainedMaze& t, const std::vector<MazeState>& states) {
  Embedder& e = *t.embedder;
  nn::Matf w(e.feature_dim(), Eigen::Index(states.size())), mu;
  std::vector<uint8_t> img;
  for (size_t i = 0; i < states.size(); ++i) {
    t.maze.render(states[i], img);
    e.extractor().extract(view_of(t.maze, img), nullptr, w.col(Eigen::Index(i)).data());
  }
  EmbedModel<float>::EncodeWorkspace ws;
  e.model().encode_mean(nn::cmap(w), mu, ws);
  return mu;
}

MazeTriple table2_states(const TrainedMaze& t) {
  // Room: the top corridor is rows 1-2, x 1..8; corridor: the top row, x 1..6.
  return {{1.5, 1.5}, {2.5, 1.5}, {4.5, 1.5}};
}

Table2Row table2_row(const nn::Matf& x) {
  return {(x.col(0) - x.col(1)).norm(), (x.col(0) - x.col(2)).norm()};
}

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
  const double ma = std::accumulate(ra.begin(), ra.end(), 0.0) / double(ra.size());
  const double mb = std::accumulate(rb.begin(), rb.end(), 0.0) / double(rb.size());
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < ra.size(); ++i) {
    sab += (ra[i] - ma) * (rb[i] - mb);
    saa += (ra[i] - ma) * (ra[i] - ma);
    sbb += (rb[i] - mb) * (rb[i] - mb);
  }
  return sab / std::sqrt(saa * sbb);
}

MazeScores maze_scores(TrainedMaze& t, int probes) {
  std::vector<MazeState> probe;
  for (int i = 0; i < probes; ++i) probe.push_back(t.maze.sample_free(t.rng));
  const nn::Matf mu = maze_latents(t, probe), px = maze_pixels(t.maze, probe);
  std::vector<double> dl, dp, dg, de;
  for (size_t i = 0; i < probe.size(); ++i) {
    const auto g = t.maze.geodesic_from(probe[i], probe);
    for (size_t j = i + 1; j < probe.size(); ++j) {
      dg.push_back(g[j]);
      de.push_back(std::hypot(probe[i].x - probe[j].x, probe[i].y - probe[j].y));
      dl.push_back((mu.col(Eigen::Index(i)) - mu.col(Eigen::Index(j))).norm());
      dp.push_back((px.col(Eigen::Index(i)) - px.col(Eigen::Index(j))).norm());
    }
  }
  MazeScores r;
  r.latent = spearman(dl, dg);
  r.pixels = spearman(dp, dg);
  r.euclid = spearman(de, dg);
  r.latent_euclid = spearman(dl, de);
  r.pairs = dg.size();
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
  r.local_pairs = lg.size();
  return r;
}

void write_distance_map(TrainedMaze& t, const MazeState& from, const std::string& png_path) {
  constexpr int kSub = 4, kPx = 8;  // quarter cells of 8 x 8 px
  const PointMaze& maze = t.maze;
  const int R = maze.rows() * kSub, C = maze.cols() * kSub;
  std::vector<MazeState> places{from};
  std::vector<std::pair<int, int>> where;
  for (int r = 0; r < R; ++r)
    for (int c = 0; c < C; ++c) {
      MazeState s{(c + 0.5) / kSub, (r + 0.5) / kSub};
      if (!maze.is_free(s)) continue;
      places.push_back(s);
      where.emplace_back(r, c);
    }
  const nn::Matf mu = maze_latents(t, places), px = maze_pixels(maze, places);
  const std::vector<MazeState> targets(places.begin() + 1, places.end());
  const std::vector<double> geo = maze.geodesic_from(from, targets);
  std::vector<std::vector<double>> panels(3, std::vector<double>(targets.size()));
  for (size_t i = 0; i < targets.size(); ++i) {
    panels[0][i] = geo[i];
    panels[1][i] = (mu.col(Eigen::Index(i + 1)) - mu.col(0)).norm();
    panels[2][i] = (px.col(Eigen::Index(i + 1)) - px.col(0)).norm();
  }
  const char* titles[3] = {"geodesic", "latent (ADM)", "pixels L2"};
  const int W = C * kPx, H = R * kPx, top = 22, gap = 8;
  cv::Mat out(H + top, 3 * W + 2 * gap, CV_8UC3, cv::Scalar(255, 255, 255));
  for (int p = 0; p < 3; ++p) {
    const double hi = std::max(1e-12, *std::max_element(panels[p].begin(), panels[p].end()));
    cv::Mat gray(R, C, CV_8UC1, cv::Scalar(0)), mask(R, C, CV_8UC1, cv::Scalar(0));
    for (size_t i = 0; i < targets.size(); ++i) {
      gray.at<uint8_t>(where[i].first, where[i].second) = uint8_t(std::lround(255 * panels[p][i] / hi));
      mask.at<uint8_t>(where[i].first, where[i].second) = 255;
    }
    cv::Mat color, big, big_mask;
    cv::applyColorMap(gray, color, cv::COLORMAP_VIRIDIS);
    color.setTo(cv::Scalar(128, 128, 128), mask == 0);  // walls and places the disk cannot be
    cv::resize(color, big, cv::Size(W, H), 0, 0, cv::INTER_NEAREST);
    const int x0 = p * (W + gap);
    big.copyTo(out(cv::Rect(x0, top, W, H)));
    cv::circle(out, cv::Point(x0 + int(from.x * kSub * kPx), top + int(from.y * kSub * kPx)), kPx, cv::Scalar(180, 105, 255),
               -1);  // pink, as the paper marks it
    cv::putText(out, titles[p], cv::Point(x0 + 4, 16), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
  }
  if (!cv::imwrite(png_path, out)) throw std::runtime_error("cannot write " + png_path);
}

}  // namespace lane::embedder
