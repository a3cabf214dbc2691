#include "learner/train_batch.h"

#include <cmath>

namespace lane::learner {

namespace {
template <class V>
bool all_finite(const V& v) {
  for (auto x : v)
    if (!std::isfinite(x)) return false;
  return true;
}
}  // namespace

bool from_batch(const Batch& b, const PolicySpec& spec, TrainBatch& out, std::string* why) {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  const size_t n = b.size();
  if (n == 0) return fail("empty batch");
  if (b.action_dim != spec.action_dim)
    return fail("action_dim " + std::to_string(b.action_dim) + ", expected " + std::to_string(spec.action_dim));
  // Proprio in the batch is ignored by a policy that does not use it (pixels only, as the paper).
  const bool use_proprio = spec.proprio_dim > 0;
  if (use_proprio && b.proprio_dim != spec.proprio_dim)
    return fail("proprio_dim " + std::to_string(b.proprio_dim) + ", expected " + std::to_string(spec.proprio_dim));
  if (spec.pixels() && (b.n_cameras != spec.n_cameras || b.height != spec.height || b.width != spec.width))
    return fail("images " + std::to_string(b.n_cameras) + "x" + std::to_string(b.height) + "x" +
                std::to_string(b.width) + ", expected " + std::to_string(spec.n_cameras) + "x" +
                std::to_string(spec.height) + "x" + std::to_string(spec.width));
  const size_t img = spec.pixels() ? size_t(spec.image_bytes()) : 0;
  if ((spec.pixels() && (b.obs.size() != n * img || b.next_obs.size() != n * img)) ||
      b.actions.size() != n * size_t(spec.action_dim) || b.proprio.size() != n * size_t(b.proprio_dim) ||
      b.next_proprio.size() != n * size_t(b.proprio_dim) || b.reward_dense.size() != n ||
      b.terminal.size() != n || b.weights.size() != n || b.is_demo.size() != n || b.bonus.size() != n)
    return fail("per-tuple array sizes disagree");
  if (!all_finite(b.actions) || !all_finite(b.proprio) || !all_finite(b.next_proprio) ||
      !all_finite(b.reward_dense) || !all_finite(b.weights) || !all_finite(b.bonus))
    return fail("NaN or Inf in the batch");
  for (float a : b.actions)
    if (a < -1.f || a > 1.f) return fail("action outside [-1, 1]");
  for (float w : b.weights)
    if (w < 0.f) return fail("negative importance weight");

  out.size = int(n);
  if (spec.pixels()) {
    out.obs.resize(n * img);
    out.next_obs.resize(n * img);
    for (size_t i = 0; i < n; ++i) {
      stack_cameras(b.obs.data() + i * img, spec.n_cameras, spec.height, spec.width, out.obs.data() + i * img);
      stack_cameras(b.next_obs.data() + i * img, spec.n_cameras, spec.height, spec.width,
                    out.next_obs.data() + i * img);
    }
  } else {
    out.obs.clear();
    out.next_obs.clear();
  }
  out.proprio = nn::CMap<float>(b.proprio.data(), spec.proprio_dim, Eigen::Index(n));
  out.next_proprio = nn::CMap<float>(b.next_proprio.data(), spec.proprio_dim, Eigen::Index(n));
  out.action = nn::CMap<float>(b.actions.data(), spec.action_dim, Eigen::Index(n));
  out.reward.resize(1, Eigen::Index(n));
  out.not_done.resize(1, Eigen::Index(n));
  out.weight.resize(1, Eigen::Index(n));
  out.demos = 0;
  double bonus = 0;
  for (size_t i = 0; i < n; ++i) {
    out.reward(0, Eigen::Index(i)) = b.reward_dense[i];
    out.not_done(0, Eigen::Index(i)) = b.terminal[i] ? 0.f : 1.f;  // truncated: still bootstraps
    out.weight(0, Eigen::Index(i)) = b.weights[i];
    out.demos += b.is_demo[i] ? 1 : 0;
    bonus += b.bonus[i];
  }
  out.mean_bonus = bonus / double(n);
  out.ids = b.ids;
  return true;
}

}  // namespace lane::learner
