// The embedder's schedule and state without any transport (DESIGN.md 2): caches frozen features
// of every record, trains the model every `embed_every` env steps in bounded slices (so the
// service keeps serving while a round runs), then recomputes the demo latents, epsilon and every
// transition's nearest demo and bonus. New records get a bonus from the current model at once.
// Owns the extractor, cache and models; not thread-safe (one service thread).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "core/bus/batch_codec.h"
#include "embedder/feature_cache.h"
#include "embedder/features.h"
#include "embedder/model.h"
#include "embedder/relabel.h"
#include "embedder/trainer.h"
#include "lane/transition_t.hpp"

namespace lane::embedder {

struct EmbedderOptions {
  FeatureSpec features;
  ModelSpec model;      // feature_dim is set from the extractor
  TrainOptions train;
  BonusParams bonus;
  int aug_views = 2;    // augmented views cached per record (plus the unaugmented one)
  int embed_every = 300;  // env steps (non-demo transitions) between training rounds
  // Each round starts at a multiple r * embed_every of the env steps and its model is served
  // (relabel, bonuses) at exactly r * embed_every + serve_lag env steps, however fast the round
  // trains: a model done early is held, actors paced to pace_steps() wait for a late one. So the
  // bonuses' timing in env steps does not depend on the machine's speed (docs/DECISIONS.md,
  // "The embedder's serve point"). In env steps (embedder.serve_lag x embed_every); -1: serve
  // each model when its round ends, the actors unpaced.
  int64_t serve_lag = -1;
  // Online transitions trained on: at each round's start the oldest beyond this leave the cache
  // (the paper trains on the replay's FIFO buffer; 0 = keep all).
  int64_t capacity = 0;
  // A trained model whose latent means of the cached transitions spread less than this (RMS
  // distance to their centroid) has collapsed (every state at one point: epsilon 0, every
  // transition "near" a demo) and is rejected; healthy models measured 0.09-1.5, collapsed 0-0.012.
  double min_spread = 0.02;
  uint32_t seed = 1;
};

struct BonusEntry {
  RecordKey key;  // of the reached observation o'
  float bonus = 0;
};

struct EmbedderStatus {
  int64_t model_version = 0;  // 0: untrained (no bonuses published)
  double epsilon = 0;
  LossTerms loss;             // means over the end of the last round
  double near_fraction = 0;   // fraction of transitions within the bonus radius of a demo state
  int64_t n_transitions = 0;
  int n_demos = 0;
  int train_iters = 0;        // steps of the last round
  double spread = 0;          // latent spread of the last trained model (see min_spread)
  int64_t rejected_models = 0;  // rounds whose model collapsed and was not served
};

class Embedder {
 public:
  // Throws FeatureError (extractor cannot be built, e.g. the ONNX file does not load).
  explicit Embedder(const EmbedderOptions& o);

  const EmbedderOptions& options() const { return o_; }
  int feature_dim() const { return extractor_->dim(); }
  FeatureExtractor& extractor() { return *extractor_; }
  const FeatureCache& cache() const { return cache_; }
  EmbedModel<float>& model() { return serving_; }

  // Adds one record; validates first and changes nothing on bad input (throws FeatureError:
  // wrong sizes, NaN features or actions). Returns the cache index, -1 for a duplicate.
  int64_t add_record(const RecordKey& key, const ObservationView& obs, const float* action, int action_dim,
                     bool is_demo, bool terminal, bool from_stream);
  int64_t add_transition(const transition_t& t, bool from_stream = true);
  // The observations of every tuple of a replay scan page (o has step - 1): o' with the tuple's
  // action, and o when it is a reset (step 0). A mid-episode o is left to its own tuple: a page
  // does not carry the action that reached it, and a record is never cached without it (a later
  // link would make a transition of a zero action). Returns records added; `reached` (when given) gets the cache index of each tuple's o', new or already cached.
  // missed_from_stream: the records are ones the live stream lost (a rescan), so new online ones
  // count as env steps for the round schedule; a start-up scan's are counted by the checkpoint.
  int add_scan(const Batch& b, std::vector<int64_t>* reached = nullptr, bool missed_from_stream = false);

  // Bonuses of the given records under the current model (empty before the first trained
  // model); only records with step > 0.
  std::vector<BonusEntry> bonus_now(const std::vector<int64_t>& records);

  // True when a training round should start (its schedule point reached, no round in progress).
  bool round_due() const;
  // A round's training ended and its model waits for its serve point (serve_lag >= 0).
  bool holding() const { return held_; }
  // True when a held model's serve point is reached (or release_hold() was called).
  bool serve_due() const { return held_ && (released_ || env_steps_ >= round_at_ + o_.serve_lag); }
  // Serve the held model at the next work() call, before its serve point (the service's way out
  // of a run whose env steps stopped short of it: a lost actor).
  void release_hold() { released_ = held_; }
  // The run env steps the actors may take before the next model is served: its round's schedule
  // point + serve_lag (the round in progress or held, else the next one). -1 with serve_lag < 0.
  int64_t pace_steps() const;
  // Runs up to max_steps training steps, starting a round when due (first dropping the oldest
  // online records beyond the capacity: cache indices held before the call are then invalid).
  // Returns true when a round ended in this call (served at its serve point): the serving model
  // was replaced, or the round rejected; call relabel() next.
  bool work(int max_steps);
  // Recomputes the demo latents, epsilon and the bonus of every cached transition (Eq. 11-13)
  // with the serving model; updates the status.
  std::vector<BonusEntry> relabel();

  const EmbedderStatus& status() const { return status_; }
  int64_t evicted_records() const { return evicted_; }
  // The demo states' latents under the serving model, as of the last relabel().
  const DemoLatents& demo_latents() const { return demo_; }
  int64_t env_steps() const { return env_steps_; }
  bool training() const { return trainer_.active(); }

  // Latent means of records (view 0), (latent_dim, n).
  void latents(const std::vector<int64_t>& records, nn::Matf& out);
  // Checkpoint support: the serving model's parameters, the optimizer and counters.
  nn::ParamList<float> params() { return serving_.params(); }
  Trainer& trainer() { return trainer_; }
  void restore(int64_t model_version, int64_t env_steps);  // after params were loaded
  // After a start-up scan: the env-step count is at least the online transitions cached. A
  // restored checkpoint's count misses the steps stored between that checkpoint and a crash,
  // and an actor paced to the rounds (E2C) would otherwise wait for steps that never come.
  void count_cached_steps();

 private:
  void check_action(const float* a, int n) const;
  void latents_of(EmbedModel<float>& m, const std::vector<int64_t>& records, nn::Matf& out);
  double latent_spread(EmbedModel<float>& m);
  EmbedderOptions o_;
  std::unique_ptr<FeatureExtractor> extractor_;
  FeatureCache cache_;
  std::mt19937 rng_;
  EmbedModel<float> serving_, training_;
  Trainer trainer_;
  DemoLatents demo_;
  double epsilon_ = 0;
  EmbedderStatus status_;
  int64_t env_steps_ = 0;
  int64_t round_at_ = 0;       // schedule point of the round in progress / held / last served
  int64_t next_round_at_ = 0;  // schedule point of the next round (set in the constructor)
  bool held_ = false, released_ = false;
  int64_t online_transitions_ = 0;  // non-demo transitions added (evicted ones included)
  int64_t evicted_ = 0;             // online records dropped at the capacity
  std::vector<float> views_;
  EmbedModel<float>::EncodeWorkspace ws_;
};

// Model spec with feature_dim from the extractor (helper for the CLI tools and tests).
ModelSpec model_spec_for(const EmbedderOptions& o, int feature_dim);

}  // namespace lane::embedder
