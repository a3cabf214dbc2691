#include "learner/sac_losses.h"

#include <algorithm>

namespace lane::learner {

float td_target(float reward, float not_done, float q1_next, float q2_next, float logp_next, float temperature,
                float gamma, const ValueClip& clip, bool* clipped) {
  const float v = std::min(q1_next, q2_next) - temperature * logp_next;
  const float y = reward + gamma * not_done * v;
  const float out = clip.on ? std::min(std::max(y, clip.lo), clip.hi) : y;
  if (clipped) *clipped = out != y;
  return out;
}

float actor_loss(const nn::Matf& q1, const nn::Matf& q2, const nn::Matf& logp, float temperature, nn::Matf& d_q1,
                 nn::Matf& d_q2) {
  const Eigen::Index n = q1.cols();
  const float inv_n = 1.f / float(n);
  d_q1.setZero(1, n);
  d_q2.setZero(1, n);
  float loss = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const bool first = q1(0, i) <= q2(0, i);
    loss += temperature * logp(0, i) - (first ? q1(0, i) : q2(0, i));
    (first ? d_q1 : d_q2)(0, i) = -inv_n;
  }
  return loss * inv_n;
}

float temperature_loss(float temperature, float entropy, float target_entropy) {
  return temperature * (entropy - target_entropy);
}

}  // namespace lane::learner
