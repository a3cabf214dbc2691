#include "learner/tdmpc_batch.h"

#include <cstring>

#include "learner/train_batch.h"

namespace lane::learner {

bool from_window_batch(const Batch& b, const TdmpcSpec& spec, int horizon, SeqBatch& out, std::string* why) {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (horizon < 1 || b.seq_len != horizon)
    return fail("windows of " + std::to_string(b.seq_len) + " tuples, expected " + std::to_string(horizon));
  const size_t H = size_t(horizon);
  if (b.size() == 0)
    return fail("no window in the batch: no run in the replay is " + std::to_string(H) +
                " tuples long yet (episodes shorter than tdmpc.horizon are never served)");
  if (b.size() % H != 0) return fail("no whole window in the batch");
  TrainBatch tb;  // the single-tuple checks and the camera stacking, once per tuple
  if (!from_batch(b, spec.obs, tb, why)) return false;
  const Eigen::Index W = Eigen::Index(b.size() / H);
  const size_t img = spec.pixels() ? size_t(spec.obs.image_bytes()) : 0;
  out.size = int(W);
  out.obs.assign(spec.pixels() ? H + 1 : 0, std::vector<uint8_t>(size_t(W) * img));
  out.proprio.assign(H + 1, nn::Matf(spec.obs.proprio_dim, W));
  out.action.assign(H, nn::Matf(spec.action_dim(), W));
  out.reward.assign(H, nn::Matf(1, W));
  out.not_done.assign(H, nn::Matf(1, W));
  out.weight.resize(1, W);
  out.ids = b.ids;
  out.demos = 0;
  for (Eigen::Index i = 0; i < W; ++i) {
    const Eigen::Index first = i * Eigen::Index(H);
    out.weight(0, i) = tb.weight(0, first);
    out.demos += b.is_demo[size_t(first)] ? 1 : 0;
    for (size_t t = 0; t < H; ++t) {
      const Eigen::Index k = first + Eigen::Index(t);
      if (img) std::memcpy(out.obs[t].data() + size_t(i) * img, tb.obs.data() + size_t(k) * img, img);
      out.proprio[t].col(i) = tb.proprio.col(k);
      out.action[t].col(i) = tb.action.col(k);
      out.reward[t](0, i) = tb.reward(0, k);
      out.not_done[t](0, i) = tb.not_done(0, k);
    }
    const Eigen::Index last = first + Eigen::Index(H) - 1;
    if (img) std::memcpy(out.obs[H].data() + size_t(i) * img, tb.next_obs.data() + size_t(last) * img, img);
    out.proprio[H].col(i) = tb.next_proprio.col(last);
  }
  return true;
}

}  // namespace lane::learner
