// LaNE's E2C baseline (paper Fig. 5): model-predictive control in the embedder's locally linear
// latent space, a quadratic cost toward the demonstrations' goal latent. As a PlanningModel for
// the MPPI planner (core/mppi.h): step z' = A z + B a + c (EmbedModel::predict_mean), reward
// -||z' - z_goal||^2, no terminal value, no policy. Borrows the model; single-threaded.
#pragma once

#include "core/mppi.h"
#include "embedder/model.h"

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

}  // namespace lane::embedder
