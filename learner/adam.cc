#include "learner/adam.h"

#include "core/nn/serialize.h"

namespace lane::learner {
namespace {
// The step count as two exactly representable floats (24-bit halves).
constexpr double kHalf = 16777216.0;
}  // namespace

std::vector<uint8_t> save_adam(Adam& adam) {
  nn::Param<float> t("adam.t", 1, 2);
  const double steps = static_cast<double>(adam.steps());
  t.value(0, 0) = static_cast<float>(std::floor(steps / kHalf));
  t.value(0, 1) = static_cast<float>(steps - std::floor(steps / kHalf) * kHalf);
  nn::ParamList<float> ps = adam.state();
  ps.push_back(&t);
  return nn::serialize_params(ps);
}

void load_adam(Adam& adam, const std::vector<uint8_t>& bytes) {
  nn::Param<float> t("adam.t", 1, 2);
  nn::ParamList<float> ps = adam.state();
  ps.push_back(&t);
  nn::deserialize_params(bytes, ps);
  adam.set_steps(static_cast<int64_t>(double(t.value(0, 0)) * kHalf + double(t.value(0, 1))));
}

}  // namespace lane::learner
