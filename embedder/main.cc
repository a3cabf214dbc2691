// lane-embedder: the LaNE embedder service (`run`, the default) and its offline tools
// (`distance`, `project`, `near`, `fit`). See docs/EMBEDDER.md.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "core/bus_security.h"
#include "core/cli.h"
#include "core/log.h"
#include "core/nn/optim.h"
#include "core/node.h"
#include "core/record_db.h"
#include "core/signals.h"
#include "core/transport.h"
#include "embedder/fit.h"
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
  RecordDb db = open_records(records);
  const EmbeddedRecords r = embed_records(m, db, max_points);
  std::vector<float> progress;
  for (size_t j = 0; j < r.demos.size(); ++j)
    progress.push_back(float(r.demos.t[j]) / float(std::max(1, r.demos.length[size_t(r.demos.demo[j])])));
  write_projection_png(out, r.demos.z, progress, r.demos.demo, r.others);
  std::printf("wrote %s: %zu demo states (%zu demos), %lld episode states\n", out.c_str(), r.demos.size(),
              r.demos.length.size(), static_cast<long long>(r.others.cols()));
  return 0;
}

int run_near(const std::string& model_path, const std::string& records, int64_t max_states) {
  LoadedModel m = load_model(model_path);
  RecordDb db = open_records(records);
  const NearReport n = near_report(embed_records(m, db, max_states));
  std::printf("# nearest-demo distance d of the non-demo, non-goal states (model version %lld, epsilon %.4f)\n",
              static_cast<long long>(m.version), n.epsilon);
  std::printf("states %lld, of episodes that reached the goal %lld; median d/epsilon %.2f\n",
              static_cast<long long>(n.states), static_cast<long long>(n.goal_episode_states), n.median_ratio);
  std::printf("squared-distance gate of the authors' code (d^2 <= mean step d^2): d <= %.2f epsilon\n",
              n.rms_step_ratio);
  std::printf("%-12s %8s %14s   matched demo progress t*/T: %5s %6s %6s %7s\n", "radius", "states", "goal-episode",
              "0-25%", "25-50%", "50-75%", "75-100%");
  for (size_t k = 0; k < NearReport::kRadii.size(); ++k)
    std::printf("d <= %g eps %7.1f%% %13.1f%%   %27s %4.0f%% %5.0f%% %5.0f%% %6.0f%%\n", NearReport::kRadii[k],
                100 * n.within[k], 100 * n.within_goal_episodes[k], "", 100 * n.phase[k][0], 100 * n.phase[k][1],
                100 * n.phase[k][2], 100 * n.phase[k][3]);
  return 0;
}

int run_fit(const EmbedderConfig& ec, const std::string& records, const std::string& out) {
  if (std::filesystem::exists(out)) throw ConfigError("fit: --out '" + out + "' exists; give a new file");
  RecordDb db = open_records(records);
  const int64_t total = db.count() - db.count(true);
  Embedder e(to_options(ec));
  const FitReport r = fit_records(e, db, [&](const EmbedderStatus& s) {
    std::fprintf(stderr, "\rround %lld: model v%lld | epsilon %.4f | near %.1f%% | spread %.3f | %d iters | env steps %lld/%lld   ",
                 static_cast<long long>(s.model_version + s.rejected_models), static_cast<long long>(s.model_version),
                 s.epsilon, 100 * s.near_fraction, s.spread, s.train_iters, static_cast<long long>(e.env_steps()),
                 static_cast<long long>(total));
  });
  std::fprintf(stderr, "\n");
  if (r.status.model_version == 0) throw ConfigError("fit: no model was trained (too few records for embed_every?)");
  CheckpointStore(out).save(make_checkpoint(e), 1);
  std::printf("wrote %s: model v%lld after %d rounds on %lld records (%lld rejected), epsilon %.4f, near %.1f%%\n",
              out.c_str(), static_cast<long long>(r.status.model_version), r.rounds, static_cast<long long>(r.records),
              static_cast<long long>(r.rejected), r.status.epsilon, 100 * r.status.near_fraction);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"lane-embedder: LaNE representation learning and exploration bonuses (run | distance | project | near | fit)", "lane-embedder"};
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
  auto* near = app.add_subcommand("near", "how much experience the bonus reaches: nearest-demo distances in epsilons");
  int64_t max_states = -1;
  near->add_option("--model", model_path, "embedder checkpoint db")->required();
  near->add_option("--records", records, "RecordDb with demos and episodes (replay store)")->required();
  near->add_option("--max-states", max_states, "non-demo states used at most, evenly over the file (-1: all)");
  auto* fit = app.add_subcommand(
      "fit", "train the embedder offline on a run's records with the config's embedder.* keys, on the service's "
             "schedule; writes the final model as a new checkpoint db (for near / project)");
  std::string fit_out;
  fit->add_option("--records", records, "RecordDb with demos and episodes (replay store)")->required();
  fit->add_option("--out", fit_out, "checkpoint db to create")->required();
  app.add_subcommand("run", "run the service (default)")->fallthrough();
  fit->fallthrough();
  distance->fallthrough();
  project->fallthrough();
  near->fallthrough();
  std::string db_flag;
  app.add_option("--db", db_flag, "run database for the embedder's checkpoints (overrides embedder.db)");
  return run_cli(app, argc, argv, [&]() -> int {
    Config cfg;
    EmbedderConfig ec;
    register_config(cfg, ec);
    BusSecurity security;
    register_bus_security(cfg, &security, /*owner=*/false);
    apply_config(cfg, common);
    if (!db_flag.empty()) ec.db = db_flag;
    init_logging("embedder", common.log_level);
    nn::set_num_threads(ec.threads);
    if (distance->parsed()) return run_distance(model_path, pngs, states);
    if (project->parsed()) return run_project(model_path, records, out, max_points);
    if (near->parsed()) return run_near(model_path, records, max_states);
    if (fit->parsed()) return run_fit(ec, records, fit_out);
    try {  // config and features (e.g. an ONNX file that does not load) checked before any LCM I/O
      make_feature_extractor(to_options(ec).features);
    } catch (const FeatureError& e) {
      throw ConfigError(std::string("embedder features: ") + e.what());
    }
    if (config_check_only(common, "lane-embedder")) return 0;
    install_stop_handlers();
    auto key = bus_key(security, "lane-embedder");
    auto transport = make_lcm_transport(lcm_url(common));
    Node node(*transport, "embedder", key, security.max_clock_skew_s);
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
