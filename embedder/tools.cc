#include "embedder/tools.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/config.h"
#include "core/nn/serialize.h"
#include "embedder/checkpoint.h"
#include "embedder/embedder_config.h"

namespace lane::embedder {

LoadedModel load_model(const std::string& db_path, int64_t version) {
  if (!std::filesystem::exists(db_path)) throw ConfigError("model file '" + db_path + "' not found");
  CheckpointStore store(db_path);
  auto c = version < 0 ? store.latest() : store.version(version);
  if (!c && version < 0) throw ConfigError("no embedder checkpoint in " + db_path);
  if (!c) {
    std::string kept;
    for (const auto& [v, steps] : store.versions()) kept += (kept.empty() ? "" : " ") + std::to_string(v);
    throw ConfigError("no embedder model version " + std::to_string(version) + " in " + db_path + " (kept: " +
                      (kept.empty() ? "none" : kept) + ")");
  }
  LoadedModel m;
  decode_specs(c->specs, m.spec, m.features);
  m.version = c->model_version;
  m.env_steps = c->env_steps;
  std::mt19937 rng(0);
  m.model = std::make_unique<EmbedModel<float>>(m.spec, rng);
  nn::deserialize_params(c->params, m.model->params());
  m.extractor = make_feature_extractor(m.features);
  if (m.extractor->dim() != m.spec.feature_dim)
    throw FeatureError("checkpoint features give " + std::to_string(m.extractor->dim()) + " dims, model expects " +
                       std::to_string(m.spec.feature_dim));
  return m;
}

nn::Matf LoadedModel::embed(const nn::Matf& w) const {
  EmbedModel<float>::EncodeWorkspace ws;
  nn::Matf mu;
  model->encode_mean(nn::cmap(w), mu, ws);
  return mu;
}

std::vector<float> png_features(const LoadedModel& m, const std::string& path) {
  cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  if (bgr.empty()) throw FeatureError("cannot read image '" + path + "'");
  const int cams = m.features.cameras;
  if (bgr.cols % cams != 0)
    throw FeatureError("'" + path + "': width " + std::to_string(bgr.cols) + " is not " + std::to_string(cams) +
                       " cameras side by side");
  const int w = bgr.cols / cams, h = bgr.rows;
  std::vector<uint8_t> buf(size_t(cams) * h * w * 3);
  for (int c = 0; c < cams; ++c) {
    cv::Mat rgb(h, w, CV_8UC3, buf.data() + size_t(c) * h * w * 3);
    cv::cvtColor(bgr(cv::Rect(c * w, 0, w, h)), rgb, cv::COLOR_BGR2RGB);
  }
  std::vector<float> f(size_t(m.extractor->dim()));
  m.extractor->extract({cams, h, w, buf.data(), nullptr, 0}, nullptr, f.data());
  return f;
}

std::vector<float> maze_features(const LoadedModel& m, const PointMaze& maze, const MazeState& s) {
  std::vector<uint8_t> img;
  maze.render(s, img);
  std::vector<float> f(size_t(m.extractor->dim()));
  m.extractor->extract({1, maze.height_px(), maze.width_px(), img.data(), nullptr, 0}, nullptr, f.data());
  return f;
}

nn::Matf pairwise_distances(const nn::Matf& z) {
  nn::Matf d(z.cols(), z.cols());
  for (Eigen::Index i = 0; i < z.cols(); ++i)
    for (Eigen::Index j = 0; j < z.cols(); ++j) d(i, j) = (z.col(i) - z.col(j)).norm();
  return d;
}

RecordDb open_records(const std::string& path) {
  if (!std::filesystem::exists(path)) throw ConfigError("records file '" + path + "' not found");
  return RecordDb(path);
}

EmbeddedRecords embed_records(const LoadedModel& m, RecordDb& db, int64_t max_others, bool raw_features,
                              int64_t until_env_step) {
  EmbeddedRecords r;
  const Eigen::Index dim = m.extractor->dim(), latent = raw_features ? dim : m.spec.latent_dim;
  auto embed = [&](const nn::Matf& w) { return raw_features ? w : m.embed(w); };
  // The stride spreads max_others over the records used: with until_env_step, about that many
  // steps plus one reset per 40 (the count is not known before the pass).
  int64_t n_other = db.count() - db.count(true);
  if (until_env_step >= 0) n_other = std::min(n_other, until_env_step + until_env_step / 40 + 1);
  const int64_t stride = max_others < 0 || n_other <= max_others ? 1 : (n_other + max_others - 1) / max_others;
  std::map<std::pair<int, int64_t>, std::vector<std::pair<int, std::vector<float>>>> demos;
  std::map<std::pair<int, int64_t>, int64_t> episode_index;
  constexpr Eigen::Index kBlock = 1024;  // features of one block at a time: the file may be large
  nn::Matf w(dim, kBlock);
  Eigen::Index filled = 0;
  std::vector<float> z;
  auto flush = [&] {
    if (filled == 0) return;
    const nn::Matf mu = embed(w.leftCols(filled));
    z.insert(z.end(), mu.data(), mu.data() + mu.size());
    filled = 0;
  };
  int64_t k = 0, env_steps = 0;
  db.for_each([&](int64_t, const transition_t& t) {
    const ObservationView v{t.n_cameras, t.height, t.width, t.images.data(), t.proprio.data(), t.proprio_dim};
    if (t.is_demo) {
      std::vector<float> f(static_cast<size_t>(dim));
      m.extractor->extract(v, nullptr, f.data());
      demos[{t.actor_id, t.episode_id}].push_back({t.step, std::move(f)});
      return true;
    }
    if (until_env_step >= 0) {  // past the limit: skipped, but read on (demos may follow)
      if (t.step > 0) ++env_steps;
      if (env_steps > until_env_step || (t.step == 0 && env_steps == until_env_step)) {
        env_steps = until_env_step + 1;
        return true;
      }
    }
    const auto it = episode_index.emplace(std::make_pair(int(t.actor_id), int64_t(t.episode_id)),
                                          int64_t(episode_index.size())).first;
    if (it->second == int64_t(r.episode_reached_goal.size())) {
      r.episode_reached_goal.push_back(false);
      r.episode_length.push_back(0);
    }
    if (t.terminal) r.episode_reached_goal[size_t(it->second)] = true;
    int& length = r.episode_length[size_t(it->second)];
    length = std::max(length, int(t.step));
    if (k++ % stride != 0) return true;
    m.extractor->extract(v, nullptr, w.col(filled++).data());
    r.others_episode.push_back(it->second);
    r.others_goal.push_back(t.terminal != 0);
    r.others_step.push_back(int(t.step));
    if (filled == kBlock) flush();
    return true;
  });
  flush();
  r.others = Eigen::Map<const nn::Matf>(z.data(), latent, Eigen::Index(z.size()) / latent);
  nn::Matf dw(dim, 0);
  for (auto& [key, steps] : demos) {
    std::sort(steps.begin(), steps.end(), [](auto& a, auto& b) { return a.first < b.first; });
    const int id = int(r.demos.length.size());
    r.demos.length.push_back(int(steps.size()) - 1);  // T_i, as the service counts it
    dw.conservativeResize(dim, dw.cols() + Eigen::Index(steps.size()));
    for (size_t t = 0; t < steps.size(); ++t) {
      dw.col(dw.cols() - Eigen::Index(steps.size() - t)) = Eigen::Map<const Eigen::VectorXf>(steps[t].second.data(), dim);
      r.demos.demo.push_back(id);
      r.demos.t.push_back(int(t));
    }
  }
  r.demos.z = dw.cols() ? embed(dw) : nn::Matf(latent, 0);
  return r;
}

NearReport near_report(const EmbeddedRecords& r) {
  NearReport out;
  out.epsilon = compute_epsilon(r.demos);
  double sq = 0;
  const std::vector<double> steps = demo_step_distances(r.demos);
  for (double d : steps) sq += d * d;
  if (out.epsilon > 0) out.rms_step_ratio = std::sqrt(sq / double(steps.size())) / out.epsilon;
  std::vector<Nearest> near;
  nearest_demos(r.demos, r.others, near);
  std::vector<double> ratios;
  std::array<int64_t, 4> in{}, in_goal{};
  std::array<std::array<int64_t, 4>, 4> phase{}, in_phase{};
  std::array<int64_t, 4> agree{};
  auto quarter_of = [](int t, int T) { return size_t(T > 0 ? std::clamp(4 * t / T, 0, 3) : 3); };
  for (size_t i = 0; i < near.size(); ++i) {
    if (r.others_goal[i] || near[i].column < 0) continue;
    const double d = double(near[i].dist);
    const double ratio = out.epsilon > 0 ? d / out.epsilon : (d > 0 ? std::numeric_limits<double>::infinity() : 0);
    ratios.push_back(ratio);
    const bool ge = r.episode_reached_goal[size_t(r.others_episode[i])];
    out.goal_episode_states += ge;
    const size_t quarter = quarter_of(near[i].t, r.demos.length[size_t(near[i].demo)]);
    const size_t own = quarter_of(r.others_step[i], r.episode_length[size_t(r.others_episode[i])]);
    if (ge) ++out.goal_phase_states[own];
    for (size_t k = 0; k < NearReport::kRadii.size(); ++k)
      if (ratio <= NearReport::kRadii[k]) {
        ++in[k];
        in_goal[k] += ge;
        ++phase[k][quarter];
        in_phase[k][own] += ge && quarter == own;
        agree[k] += ge && quarter == own;
      }
  }
  out.states = int64_t(ratios.size());
  auto frac = [](int64_t a, int64_t b) { return b > 0 ? double(a) / double(b) : 0.0; };
  for (size_t k = 0; k < 4; ++k) {
    out.within[k] = frac(in[k], out.states);
    out.within_goal_episodes[k] = frac(in_goal[k], out.goal_episode_states);
    out.phase_agreement[k] = frac(agree[k], in_goal[k]);
    for (size_t q = 0; q < 4; ++q) {
      out.phase[k][q] = frac(phase[k][q], in[k]);
      out.in_phase[k][q] = frac(in_phase[k][q], out.goal_phase_states[q]);
    }
  }
  if (!ratios.empty()) {
    std::nth_element(ratios.begin(), ratios.begin() + ptrdiff_t(ratios.size() / 2), ratios.end());
    out.median_ratio = ratios[ratios.size() / 2];
  }
  return out;
}

void write_projection_png(const std::string& path, const nn::Matf& demo_z, const std::vector<float>& demo_progress,
                          const std::vector<int>& demo_id, const nn::Matf& other_z, int size) {
  const Eigen::Index k = std::max(demo_z.rows(), other_z.rows());
  nn::Matf all(k, demo_z.cols() + other_z.cols());
  if (demo_z.cols()) all.leftCols(demo_z.cols()) = demo_z;
  if (other_z.cols()) all.rightCols(other_z.cols()) = other_z;
  if (all.cols() < 2) throw FeatureError("project: fewer than two latents to project");
  const Eigen::VectorXf mean = all.rowwise().mean();
  const nn::Matf c = all.colwise() - mean;
  Eigen::SelfAdjointEigenSolver<nn::Matf> es(c * c.transpose() / float(all.cols()));
  // Eigenvalues ascending: the last two columns are the principal axes.
  nn::Matf axes(k, 2);
  axes.col(0) = es.eigenvectors().col(k - 1);
  axes.col(1) = k > 1 ? es.eigenvectors().col(k - 2) : es.eigenvectors().col(k - 1);
  const nn::Matf p = axes.transpose() * c;
  const float lo0 = p.row(0).minCoeff(), hi0 = p.row(0).maxCoeff(), lo1 = p.row(1).minCoeff(), hi1 = p.row(1).maxCoeff();
  const int margin = 30;
  auto px = [&](Eigen::Index j) {
    const float x = (p(0, j) - lo0) / std::max(1e-6f, hi0 - lo0), y = (p(1, j) - lo1) / std::max(1e-6f, hi1 - lo1);
    return cv::Point(margin + int(x * (size - 2 * margin)), size - margin - int(y * (size - 2 * margin)));
  };
  cv::Mat img(size, size, CV_8UC3, cv::Scalar(255, 255, 255));
  for (Eigen::Index j = demo_z.cols(); j < all.cols(); ++j)
    cv::circle(img, px(j), 2, cv::Scalar(170, 170, 170), cv::FILLED, cv::LINE_AA);
  for (Eigen::Index j = 0; j < demo_z.cols(); ++j) {
    if (j > 0 && demo_id[size_t(j)] == demo_id[size_t(j - 1)])
      cv::line(img, px(j - 1), px(j), cv::Scalar(120, 120, 120), 1, cv::LINE_AA);
  }
  for (Eigen::Index j = 0; j < demo_z.cols(); ++j) {
    const float t = demo_progress[size_t(j)];
    cv::circle(img, px(j), 4, cv::Scalar(255 * (1 - t), 40, 255 * t), cv::FILLED, cv::LINE_AA);  // BGR
  }
  cv::putText(img, "PCA of latents: demos blue (start) -> red (goal), episodes grey", cv::Point(10, 18),
              cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  if (!cv::imwrite(path, img)) throw FeatureError("cannot write '" + path + "'");
}

}  // namespace lane::embedder
