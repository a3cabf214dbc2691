#include "core/policy/tdmpc_policy.h"

#include <cmath>

#include "core/nn/augment.h"

namespace lane {

TdmpcPolicy::TdmpcPolicy(TdmpcModel<float>&& model, const MppiOptions& planner, float value_std)
    : model_(std::make_unique<TdmpcModel<float>>(std::move(model))),
      planning_(std::make_unique<TdmpcPlanningModel>(*model_, value_std)),
      planner_(model_->spec().action_dim(), planner) {
  const PolicySpec& s = model_->spec().obs;
  stacked_.resize(size_t(s.pixels() ? s.image_bytes() : 0));
  proprio_.setZero(s.proprio_dim, 1);
}

TdmpcPolicy TdmpcPolicy::from_bytes(const uint8_t* data, size_t size, const MppiOptions& planner, float value_std) {
  return TdmpcPolicy(decode_tdmpc_model(data, size), planner, value_std);
}

void TdmpcPolicy::encode(const uint8_t* images, const float* proprio) {
  const PolicySpec& s = model_->spec().obs;
  if (s.pixels()) {
    stack_cameras(images, s.n_cameras, s.height, s.width, stacked_.data());
    nn::images_to_batch(stacked_.data(), 1, s.image_bytes(), s.pixel_scale, s.pixel_offset, pixels_);
  }
  for (int i = 0; i < s.proprio_dim; ++i) proprio_(i, 0) = proprio[i];
  z_ = model_->encode(pixels_, proprio_, enc_ws_);
}

void TdmpcPolicy::act(const uint8_t* images, const float* proprio, const PlanOptions& o, bool first_step,
                      std::mt19937& rng, float* action) {
  encode(images, proprio);
  planner_.plan(*planning_, z_, o.horizon, o.min_std, o.explore, first_step, rng, action);
  for (int i = 0; i < spec().action_dim(); ++i)
    if (!std::isfinite(action[i])) action[i] = 0.f;
}

void TdmpcPolicy::act_policy(const uint8_t* images, const float* proprio, float noise_std, std::mt19937& rng,
                             float* action) {
  encode(images, proprio);
  planning_->policy(z_, noise_std, rng, a_);
  for (int i = 0; i < spec().action_dim(); ++i) action[i] = std::isfinite(a_(i, 0)) ? a_(i, 0) : 0.f;
}

}  // namespace lane
