#include "embedder/e2c.h"

namespace lane::embedder {

E2cPlanningModel::E2cPlanningModel(const EmbedModel<float>& m, const nn::Matf& goal) : m_(m), goal_(goal) {
  if (goal.rows() != m.spec().latent_dim || goal.cols() != 1)
    throw nn::ShapeError("E2cPlanningModel: the goal must be one latent column");
}

void E2cPlanningModel::step(const nn::Matf& z, const nn::Matf& a, nn::Matf& z_next, nn::Matf& reward) {
  m_.predict_mean(z, a, z_next, ws_);
  reward = -(z_next.colwise() - goal_.col(0)).colwise().squaredNorm();
}

}  // namespace lane::embedder
