// lane-embedder: the LaNE embedder service (`run`, the default) and its offline tools
// (`distance`, `project`). See docs/EMBEDDER.md.
#include <spdlog/spdlog.h>

#include <cstdio>
#include <map>
#include <sstream>

#include "core/cli.h"
#include "core/log.h"
#include "core/nn/optim.h"
#include "core/node.h"
#include "core/record_db.h"
#include "core/signals.h"
#include "core/transport.h"
#include "embedder/service.h"
#include "embedder/tools.h"

using namespace lane;
using namespace lane::embedder;

namespace {

MazeState parse_state(const std::string& s) {
  MazeState m;
  if (std::sscanf(s.c_str(), "%lf,%lf", &m.x, &m.y) != 2) throw CLI::ValidationError("--maze", "expected x,y: " + s);
  return m;
}

int run_distance(const std::string& model_path, const std::vector<std::string>& pngs,
                 const std::vector<std::string>& states) {
  LoadedModel m = load_model(model_path);
  std::vector<std::vector<float>> feats;
  std::vector<std::string> names;
  for (auto& p : pngs) {
    feats.push_back(png_features(m, p));
    names.push_back(p);
  }
  PointMaze maze;
  for (auto& s : states) {
    feats.push_back(maze_features(m, maze, parse_state(s)));
    names.push_back("maze(" + s + ")");
  }
  if (feats.size() < 2) throw CLI::ValidationError("distance", "give at least two observations (--png / --maze)");
  nn::Matf w(m.spec.feature_dim, Eigen::Index(feats.size()));
  for (size_t i = 0; i < feats.size(); ++i) w.col(Eigen::Index(i)) = Eigen::Map<Eigen::VectorXf>(feats[i].data(), w.rows());
  const nn::Matf d = pairwise_distances(m.embed(w));
  std::printf("# latent distances ||mu_i - mu_j|| (model version %lld)\n", static_cast<long long>(m.version));
  for (size_t i = 0; i < names.size(); ++i) std::printf("# %zu: %s\n", i, names[i].c_str());
  for (Eigen::Index i = 0; i < d.rows(); ++i) {
    for (Eigen::Index j = 0; j < d.cols(); ++j) std::printf("%s%.5f", j ? " " : "", d(i, j));
    std::printf("\n");
  }
  return 0;
}

int run_project(const std::string& model_path, const std::string& records, const std::string& out, int max_points) {
  LoadedModel m = load_model(model_path);
  RecordDb db(records);
  std::map<std::pair<int, int64_t>, std::vector<std::pair<int, std::vector<float>>>> demos;
  std::vector<std::vector<float>> others;
  db.for_each([&](int64_t, const transition_t& t) {
    std::vector<float> f(size_t(m.extractor->dim()));
    m.extractor->extract({t.n_cameras, t.height, t.width, t.images.data(), t.proprio.data(), t.proprio_dim}, nullptr,
                         f.data());
    if (t.is_demo) {
      demos[{t.actor_id, t.episode_id}].push_back({t.step, std::move(f)});
    } else if (int(others.size()) < max_points) {
      others.push_back(std::move(f));
    }
    return true;
  });
  std::vector<std::vector<float>> dfeat;
  std::vector<float> progress;
  std::vector<int> ids;
  int id = 0;
  for (auto& [k, steps] : demos) {
    std::sort(steps.begin(), steps.end(), [](auto& a, auto& b) { return a.first < b.first; });
    const float T = float(std::max(1, steps.back().first));
    for (auto& [t, f] : steps) {
      dfeat.push_back(f);
      progress.push_back(float(t) / T);
      ids.push_back(id);
    }
    ++id;
  }
  auto to_mat = [&](const std::vector<std::vector<float>>& v) {
    nn::Matf w(m.spec.feature_dim, Eigen::Index(v.size()));
    for (size_t i = 0; i < v.size(); ++i)
      w.col(Eigen::Index(i)) = Eigen::Map<const Eigen::VectorXf>(v[i].data(), w.rows());
    return v.empty() ? nn::Matf(m.spec.latent_dim, 0) : m.embed(w);
  };
  write_projection_png(out, to_mat(dfeat), progress, ids, to_mat(others));
  std::printf("wrote %s: %zu demo states (%d demos), %zu episode states\n", out.c_str(), dfeat.size(), id,
              others.size());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"lane-embedder: LaNE representation learning and exploration bonuses (run | distance | project)", "lane-embedder"};
  CommonOptions common;
  add_common_options(app, common);
  auto* distance = app.add_subcommand("distance", "pairwise latent distances of observations under a saved model");
  std::string model_path;
  std::vector<std::string> pngs, states;
  distance->add_option("--model", model_path, "embedder checkpoint db")->required();
  distance->add_option("--png", pngs, "observation PNG (cameras side by side); repeatable");
  distance->add_option("--maze", states, "point-maze state x,y (one-camera maze model); repeatable");
  auto* project = app.add_subcommand("project", "2-D PCA plot of demo and episode latents (paper Fig. 11)");
  std::string records, out = "latents.png";
  int max_points = 5000;
  project->add_option("--model", model_path, "embedder checkpoint db")->required();
  project->add_option("--records", records, "RecordDb with demos and episodes (replay store or demo file)")->required();
  project->add_option("--out", out, "output PNG");
  project->add_option("--max-points", max_points, "episode states plotted at most");
  app.add_subcommand("run", "run the service (default)")->fallthrough();
  distance->fallthrough();
  project->fallthrough();
  std::string db_flag;
  app.add_option("--db", db_flag, "run database for the embedder's checkpoints (overrides embedder.db)");
  return run_cli(app, argc, argv, [&]() -> int {
    Config cfg;
    EmbedderConfig ec;
    register_config(cfg, ec);
    apply_config(cfg, common);
    if (!db_flag.empty()) ec.db = db_flag;
    init_logging("embedder", common.log_level);
    nn::set_num_threads(ec.threads);
    if (distance->parsed()) return run_distance(model_path, pngs, states);
    if (project->parsed()) return run_project(model_path, records, out, max_points);
    try {  // config and features (e.g. an ONNX file that does not load) checked before any LCM I/O
      make_feature_extractor(to_options(ec).features);
    } catch (const FeatureError& e) {
      throw ConfigError(std::string("embedder features: ") + e.what());
    }
    install_stop_handlers();
    auto transport = make_lcm_transport(lcm_url(common));
    Node node(*transport, "embedder");
    std::unique_ptr<EmbedderService> svc;
    try {
      svc = std::make_unique<EmbedderService>(node, ec);
    } catch (const FeatureError& e) {
      throw ConfigError(std::string("embedder features: ") + e.what());
    }
    svc->start(ec.scan_on_start);
    spdlog::info("embedder running: {} features of {} dims", ec.features, svc->embedder().feature_dim());
    svc->run();
    const auto& s = svc->stats();
    spdlog::info("stopped: {} records, {} rejected, {} rounds, {} bonus messages", s.records, s.rejected, s.rounds,
                 s.bonus_messages);
    return 0;
  });
}
