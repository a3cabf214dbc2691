// The offline tools of `lane-embedder`: load a checkpointed model, embed observations (PNG files,
// point-maze states, RecordDb records), pairwise distances, the 2-D PCA plot of demo and
// episode latents (paper Fig. 11) and how much experience the bonus reaches. Owns what it loads;
// one thread.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "core/store/record_db.h"
#include "embedder/features.h"
#include "embedder/model.h"
#include "embedder/point_maze.h"
#include "embedder/relabel.h"

namespace lane::embedder {

struct LoadedModel {
  ModelSpec spec;
  FeatureSpec features;
  int64_t version = 0, env_steps = 0;
  std::unique_ptr<EmbedModel<float>> model;
  std::unique_ptr<FeatureExtractor> extractor;
  // Latent means of feature columns w (feature_dim, n).
  nn::Matf embed(const nn::Matf& w) const;
};

// The checkpoint `version` of an embedder db (-1: the newest). Throws ConfigError when the file or
// the checkpoint is missing (naming the kept versions).
LoadedModel load_model(const std::string& db_path, int64_t version = -1);

// One observation per PNG: the cameras side by side (width = cameras x camera width).
// Throws FeatureError on an unreadable file or a width not divisible by the camera count.
std::vector<float> png_features(const LoadedModel& m, const std::string& path);
// Point-maze state rendered with the default maze (a one-camera pixels model).
std::vector<float> maze_features(const LoadedModel& m, const PointMaze& maze, const MazeState& s);

// Plain Euclidean distances between the columns of z (Eq. 10).
nn::Matf pairwise_distances(const nn::Matf& z);

// An existing RecordDb (ConfigError when the file is missing: reading never creates one).
RecordDb open_records(const std::string& path);

// A RecordDb embedded by a model: its demonstrations (each ordered by step) as DemoLatents, and
// non-demo states with their episode and whether they are goal states. At most max_others
// non-demo records (< 0: all), taken evenly over the file. raw_features: the model's frozen
// features w themselves stand for the latents (the paper's "no fine-tuning" distance; only the
// model's feature spec is used). until_env_step >= 0: only the non-demo records stored while the
// run had at most that many env steps (online records of step > 0, in file order), i.e. the
// experience a model of that age saw; an episode cut there ends there.
struct EmbeddedRecords {
  DemoLatents demos;
  nn::Matf others;                     // (latent_dim, n)
  std::vector<int64_t> others_episode;  // index into episode_reached_goal
  std::vector<bool> others_goal;       // terminal: a goal state (Eq. 13 gives it no bonus)
  std::vector<int> others_step;        // step within its episode (0: the reset observation)
  std::vector<int> episode_length;     // per non-demo episode: its last step
  std::vector<bool> episode_reached_goal;  // per non-demo episode, from all its records
};
EmbeddedRecords embed_records(const LoadedModel& m, RecordDb& db, int64_t max_others = -1, bool raw_features = false,
                              int64_t until_env_step = -1);

// How much of the experience the exploration bonus reaches (Eq. 11-13): the non-goal, non-demo
// states' distances to their nearest demo state in units of epsilon, over all of them and over
// the episodes that reached the goal, and which part of the demos they match.
struct NearReport {
  static constexpr std::array<double, 4> kRadii{1, 2, 3, 5};  // in units of epsilon
  double epsilon = 0;
  // The gate of the authors' code, squared distances on both sides (d^2 <= mean step d^2), is
  // d <= rms_step: the root mean square of the demo step distances, in units of epsilon (>= 1).
  double rms_step_ratio = 0;
  int64_t states = 0, goal_episode_states = 0;
  std::array<double, 4> within{}, within_goal_episodes{};  // fraction with d <= k epsilon
  double median_ratio = 0;                                 // median d / epsilon
  // phase[k][q]: of the states with d <= kRadii[k], the fraction matched to quarter q of their
  // demo (t* / T_i*; the last quarter holds the goal)
  std::array<std::array<double, 4>, 4> phase{};
  // in_phase[k][q]: of the goal episodes' states in quarter q of their own episode (t / T), the
  // fraction with d <= kRadii[k] whose nearest demo state lies in the same quarter of its demo:
  // how much of a successful episode's grasp (say) the bonus rewards for resembling the demos'.
  std::array<std::array<double, 4>, 4> in_phase{};
  std::array<int64_t, 4> goal_phase_states{};  // goal episodes' states per own quarter
  // Of the goal episodes' states with d <= kRadii[k], the fraction matched to their own quarter
  // (1/4 if the match ignored the phase): a distance that puts everything near everything
  // reaches many states but not the right ones.
  std::array<double, 4> phase_agreement{};
};
NearReport near_report(const EmbeddedRecords& r);

// Projects latents onto their first two principal components and draws them: demos coloured
// by progress t/T (blue -> red, lines along each demo), other episodes grey. Writes a PNG.
void write_projection_png(const std::string& path, const nn::Matf& demo_z, const std::vector<float>& demo_progress,
                          const std::vector<int>& demo_id, const nn::Matf& other_z, int size = 640);

}  // namespace lane::embedder
