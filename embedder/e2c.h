// LaNE's E2C baseline (paper Fig. 5): model-predictive control in the embedder's locally linear
// latent space, a quadratic cost toward the demonstrations' goal latent.
// - E2cPlanningModel: the PlanningModel the MPPI planner (core/policy/mppi.h) runs: step z' = A z + B a
//   + c (EmbedModel::predict_mean), reward -||z' - z_goal||^2, no terminal value, no policy.
//   Borrows the model; single-threaded.
// - The "LNE2" payload: what the embedder publishes on LANE_POLICY (`embedder.publish_planner`)
//   for the actors to plan with: the feature and model specs, the model's parameters and the
//   goal latent, the mean latent of the demos' last states.
// - E2cPolicy: what a planning actor runs with that payload: features of the observation, the
//   latent mean, one MPPI plan. Owns its model and planner; single-threaded.
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "core/policy/mppi.h"
#include "core/policy/tdmpc_policy.h"
#include "embedder/features.h"
#include "embedder/model.h"
#include "embedder/relabel.h"

namespace lane::embedder {

class E2cPlanningModel : public PlanningModel {
 public:
  // goal: (latent_dim, 1), e.g. the mean latent of the demos' last observations.
  E2cPlanningModel(const EmbedModel<float>& m, const nn::Matf& goal);
  int action_dim() const override { return m_.spec().action_dim; }
  void step(const nn::Matf& z, const nn::Matf& a, nn::Matf& z_next, nn::Matf& reward) override;
  void terminal_value(const nn::Matf& z, nn::Matf& value) override { value.setZero(1, z.cols()); }
  bool policy(const nn::Matf&, float, std::mt19937&, nn::Matf&) override { return false; }

 private:
  const EmbedModel<float>& m_;
  nn::Matf goal_;
  EmbedModel<float>::EncodeWorkspace ws_;
};

// The goal latent (latent_dim, 1): the mean over demos of each demo's last state's latent.
// Throws std::invalid_argument when there is no demo.
nn::Matf demo_goal_latent(const DemoLatents& d);

// "LNE2" payload: magic, format version, encode_specs text, nn::serialize_params of every model
// parameter, the goal latent.
bool is_e2c_model(const std::vector<uint8_t>& bytes);
std::vector<uint8_t> encode_e2c_model(EmbedModel<float>& m, const FeatureSpec& f, const nn::Matf& goal);

class E2cPolicy {
 public:
  // Throws nn::FormatError on a damaged payload, sizes outside what the embedder's config allows
  // (a hostile payload cannot make it allocate more) or onnx features naming another file than
  // `onnx_model` (the receiver's own embedder.onnx_model: a payload never chooses which file a
  // host opens); FeatureError when its features cannot be built here (that ONNX file missing on
  // this host); std::invalid_argument on planner options the planner refuses.
  static E2cPolicy from_bytes(const std::vector<uint8_t>& bytes, const MppiOptions& planner,
                              const std::string& onnx_model = "");
  E2cPolicy(E2cPolicy&&) = default;
  E2cPolicy& operator=(E2cPolicy&&) = default;

  const ModelSpec& model_spec() const { return model_->spec(); }
  const FeatureSpec& feature_spec() const { return features_; }
  const nn::Matf& goal() const { return goal_; }
  // Plans from the observation's latent mean toward the goal (o.min_std: the refit std's floor;
  // o.explore: std noise on the executed action). Writes action_dim floats in [-1, 1] (a
  // non-finite one as 0). Throws FeatureError when the observation does not fit the features.
  void act(const ObservationView& obs, const PlanOptions& o, bool first_step, std::mt19937& rng, float* action);
  // The latent mean of the last act() call (latent_dim, 1).
  const nn::Matf& latent() const { return z_; }

 private:
  E2cPolicy(std::unique_ptr<EmbedModel<float>> model, const FeatureSpec& f, const nn::Matf& goal,
            const MppiOptions& planner);
  std::unique_ptr<EmbedModel<float>> model_;  // on the heap: planning_ keeps a reference to it
  FeatureSpec features_;
  std::unique_ptr<FeatureExtractor> extractor_;
  nn::Matf goal_;
  std::unique_ptr<E2cPlanningModel> planning_;
  MppiPlanner planner_;
  std::vector<float> w_;
  nn::Matf z_;
  EmbedModel<float>::EncodeWorkspace ws_;
};

}  // namespace lane::embedder
