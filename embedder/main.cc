// lane-embedder: the LaNE embedder service (`run`, the default) and its offline tools
// (`distance`, `project`, `near`, `fit`). See docs/EMBEDDER.md.
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "core/bus/bus_security.h"
#include "core/cli.h"
#include "core/log.h"
#include "core/nn/conv_kernels.h"
#include "core/nn/optim.h"
#include "core/bus/node.h"
#include "core/store/record_db.h"
#include "core/signals.h"
#include "core/bus/transport.h"
#include "embedder/fit.h"
#include "embedder/maze_check.h"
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

// One JSON line of a NearReport (lane-embedder near --json; scripts/coverage.py reads it).
void print_near_json(const NearReport& n, const LoadedModel& m, bool raw_features, int64_t until_env_step) {
  auto arr = [](const auto& a) {
    std::string s = "[";
    for (size_t i = 0; i < a.size(); ++i) s += (i ? ", " : "") + std::to_string(a[i]);
    return s + "]";
  };
  auto arr2 = [&](const auto& a) {
    std::string s = "[";
    for (size_t i = 0; i < a.size(); ++i) s += (i ? ", " : "") + arr(a[i]);
    return s + "]";
  };
  std::printf("{\"model_version\": %lld, \"model_env_steps\": %lld, \"until_env_step\": %lld, \"features\": \"%s\", "
              "\"raw_features\": %s, "
              "\"epsilon\": %.6g, "
              "\"radii\": %s, \"states\": %lld, \"goal_episode_states\": %lld, \"median_ratio\": %.6g, "
              "\"rms_step_ratio\": %.6g, \"within\": %s, \"within_goal_episodes\": %s, \"phase\": %s, "
              "\"in_phase\": %s, \"goal_phase_states\": %s, \"phase_agreement\": %s}\n",
              static_cast<long long>(m.version), static_cast<long long>(m.env_steps), static_cast<long long>(until_env_step),
              m.features.kind.c_str(), raw_features ? "true" : "false", n.epsilon,
              arr(NearReport::kRadii).c_str(), static_cast<long long>(n.states),
              static_cast<long long>(n.goal_episode_states), n.median_ratio, n.rms_step_ratio, arr(n.within).c_str(),
              arr(n.within_goal_episodes).c_str(), arr2(n.phase).c_str(), arr2(n.in_phase).c_str(),
              arr(n.goal_phase_states).c_str(), arr(n.phase_agreement).c_str());
}

int run_near(const std::string& model_path, int64_t model_version, const std::string& records, int64_t max_states,
             int64_t until_env_step, bool raw_features, bool json) {
  LoadedModel m = load_model(model_path, model_version);
  RecordDb db = open_records(records);
  const NearReport n = near_report(embed_records(m, db, max_states, raw_features, until_env_step));
  if (json) {
    print_near_json(n, m, raw_features, until_env_step);
    return 0;
  }
  if (raw_features)
    std::printf("# nearest-demo distance d of the non-demo, non-goal states in the frozen %s features (%d dims, "
                "no latent model), epsilon %.4f\n",
                m.features.kind.c_str(), m.extractor->dim(), n.epsilon);
  else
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
  std::printf("goal episodes' states near a demo state of their own phase (quarter of t/T), per phase "
              "(states %lld / %lld / %lld / %lld):\n",
              static_cast<long long>(n.goal_phase_states[0]), static_cast<long long>(n.goal_phase_states[1]),
              static_cast<long long>(n.goal_phase_states[2]), static_cast<long long>(n.goal_phase_states[3]));
  for (size_t k = 0; k < 2; ++k)
    std::printf("d <= %g eps %47s %4.0f%% %5.0f%% %5.0f%% %6.0f%%   (of those within: %.0f%% in their own phase)\n",
                NearReport::kRadii[k], "", 100 * n.in_phase[k][0], 100 * n.in_phase[k][1], 100 * n.in_phase[k][2],
                100 * n.in_phase[k][3], 100 * n.phase_agreement[k]);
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

// One JSON line per model seed (Table 2 and the rank correlations), then the seeds' spread.
int run_maze(MazeTrainOptions o, int seeds, const std::string& png) {
  o.progress = true;
  std::vector<double> ratios;
  const uint32_t first = o.seed;
  for (int k = 0; k < seeds; ++k) {
    o.seed = first + uint32_t(k);
    TrainedMaze t = train_maze(o);
    const MazeTriple abc = table2_states(t);
    const std::vector<MazeState> three{abc.a, abc.b, abc.c};
    const Table2Row px = table2_row(maze_pixels(t.maze, three));
    if (!t.served) {
      std::printf("{\"bench\": \"embedder\", \"name\": \"maze_table2\", \"seed\": %u, \"served\": false, "
                  "\"pixel_ratio\": %.3f}\n", o.seed, px.ratio());
      std::fflush(stdout);
      continue;
    }
    const Table2Row lat = table2_row(maze_latents(t, three));
    const MazeScores sc = maze_scores(t);
    std::printf("{\"bench\": \"embedder\", \"name\": \"maze_table2\", \"layout\": \"%s\", \"decoder\": \"%s\", "
                "\"interactions\": %d, \"steps\": %d, \"seed\": %u, \"served\": true, \"latent_ab\": %.4f, "
                "\"latent_ac\": %.4f, \"latent_ratio\": %.3f, \"pixel_ab\": %.3f, \"pixel_ac\": %.3f, "
                "\"pixel_ratio\": %.3f, \"truth_ratio\": 3, \"spearman_latent\": %.3f, \"spearman_pixels\": %.3f}\n",
                o.room ? "room" : "corridor", o.broadcast ? "broadcast" : "mlp", o.interactions, o.train_steps, o.seed,
                lat.ab, lat.ac, lat.ratio(), px.ab, px.ac, px.ratio(), sc.latent, sc.pixels);
    std::fflush(stdout);
    ratios.push_back(lat.ratio());
    if (k == 0) {
      write_distance_map(t, abc.a, png);
      std::fprintf(stderr, "maze: wrote %s (geodesic | latent | pixel distance from a)\n", png.c_str());
    }
  }
  if (ratios.empty()) throw ConfigError("maze: every model was refused as collapsed (latent spread below min_spread)");
  std::sort(ratios.begin(), ratios.end());
  double mean = 0;
  for (double r : ratios) mean += r / double(ratios.size());
  std::printf("{\"bench\": \"embedder\", \"name\": \"maze_table2_seeds\", \"served\": %zu, \"of\": %d, "
              "\"latent_ratio_mean\": %.3f, \"latent_ratio_min\": %.3f, \"latent_ratio_max\": %.3f}\n",
              ratios.size(), seeds, mean, ratios.front(), ratios.back());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"lane-embedder: LaNE representation learning and exploration bonuses (run | distance | project | near | fit | maze)", "lane-embedder"};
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
  int64_t model_version = -1;
  near->add_option("--model-version", model_version,
                   "the kept model version to measure (-1: the newest; embedder.keep_every keeps a run's models)");
  near->add_option("--records", records, "RecordDb with demos and episodes (replay store)")->required();
  near->add_option("--max-states", max_states, "non-demo states used at most, evenly over the file (-1: all)");
  int64_t until_env_step = -1;
  near->add_option("--until-env-step", until_env_step,
                   "only the records stored up to this many env steps (-1: all; the model's own age: the experience it "
                   "saw)");
  bool raw_features = false;
  near->add_flag("--raw-features", raw_features,
                 "distances on the model's frozen features alone, no latent model (the paper's no-fine-tuning variant)");
  bool near_json = false;
  near->add_flag("--json", near_json, "print the report as one JSON line");
  auto* fit = app.add_subcommand(
      "fit", "train the embedder offline on a run's records with the config's embedder.* keys, on the service's "
             "schedule; writes the final model as a new checkpoint db (for near / project)");
  std::string fit_out;
  fit->add_option("--records", records, "RecordDb with demos and episodes (replay store)")->required();
  fit->add_option("--out", fit_out, "checkpoint db to create")->required();
  auto* maze = app.add_subcommand(
      "maze", "the paper's check of its distance (appendix 7.1): train on random point-maze interactions, print "
              "Table 2 (latent and pixel d(a,b), d(a,c), ratio; truth 3) per model seed, write Fig. 9's heat map");
  MazeTrainOptions maze_opt;
  maze_opt.interactions = 10000;  // the paper's count
  maze_opt.train_steps = 10000;   // Table 2's ratio comes near the paper's at 10,000, not 2,500 (docs/EMBEDDER.md)
  int maze_seeds = 3;
  std::string maze_layout = "room", maze_decoder = "broadcast", maze_png = "maze_distance.png";
  maze->add_option("--layout", maze_layout, "room (7 x 7 around a 3 x 3 block) | corridor (S-shaped)")
      ->check(CLI::IsMember({"room", "corridor"}));
  maze->add_option("--decoder", maze_decoder, "broadcast | mlp (the paper's)")->check(CLI::IsMember({"broadcast", "mlp"}));
  maze->add_option("--interactions", maze_opt.interactions, "random steps (episodes of 40)")->check(CLI::Range(40, 1000000));
  maze->add_option("--steps", maze_opt.train_steps, "training steps per model")->check(CLI::Range(1, 1000000));
  maze->add_option("--seeds", maze_seeds, "model seeds")->check(CLI::Range(1, 100));
  maze->add_option("--first-seed", maze_opt.seed, "first model seed");
  maze->add_option("--png", maze_png, "heat map of the first seed's model (Fig. 9)");
  app.add_subcommand("run", "run the service (default)")->fallthrough();
  maze->fallthrough();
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
    if (ec.bf16 && !nn::kernels::set_bf16(true))
      spdlog::warn("embedder.bf16: this build or CPU has no AVX-512 BF16 kernels; the fp32 ones run");
    // --check-config / --print-config start nothing, after a tool's subcommand as after the service
    // (`maze --print-config` used to train three mazes).
    if (!common.check_config && !common.print_config) {
      if (distance->parsed()) return run_distance(model_path, pngs, states);
      if (project->parsed()) return run_project(model_path, records, out, max_points);
      if (near->parsed())
        return run_near(model_path, model_version, records, max_states, until_env_step, raw_features, near_json);
      if (fit->parsed()) return run_fit(ec, records, fit_out);
      if (maze->parsed()) {
        maze_opt.room = maze_layout == "room";
        maze_opt.broadcast = maze_decoder == "broadcast";
        return run_maze(maze_opt, maze_seeds, maze_png);
      }
    }
    try {  // config and features (e.g. an ONNX file that does not load) checked before any LCM I/O
      make_feature_extractor(to_options(ec).features);
    } catch (const FeatureError& e) {
      throw ConfigError(std::string("embedder features: ") + e.what());
    }
    if (config_check_only(common, cfg, "lane-embedder")) return 0;
    install_stop_handlers();
    auto key = bus_key(security, "lane-embedder");
    auto transport = make_lcm_transport(lcm_url(common.lcm_url));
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
