#include "replay/synthetic.h"

namespace lane::replay {

uint8_t synthetic_pixel(int32_t actor, int64_t episode, int32_t step, size_t i) {
  return static_cast<uint8_t>(actor * 131 + episode * 31 + step * 7 + static_cast<int64_t>(i % 251));
}

float synthetic_action(int32_t step, int j) { return 0.01f * static_cast<float>(step % 50) - 0.1f * j; }

transition_t make_record(int32_t actor, int64_t episode, int32_t step, const SyntheticEpisode& e,
                         const RecordShape& shape) {
  transition_t r{};
  r.actor_id = actor;
  r.episode_id = episode;
  r.step = step;
  r.policy_version = e.demo ? -1 : 0;
  r.is_demo = e.demo;
  const bool last = step == e.steps - 1;
  r.terminal = last && e.goal;
  r.truncated = last && !e.goal;
  r.reward = step == 0 ? 0.0f : (r.terminal ? 100.0f : -1.0f);
  r.task = "synthetic";
  r.action_dim = static_cast<int8_t>(shape.action_dim);
  r.action.resize(shape.action_dim);
  for (int j = 0; j < shape.action_dim; ++j) r.action[j] = step == 0 ? 0.0f : synthetic_action(step, j);
  r.n_cameras = static_cast<int8_t>(shape.n_cameras);
  r.height = static_cast<int16_t>(shape.height);
  r.width = static_cast<int16_t>(shape.width);
  r.image_bytes = static_cast<int32_t>(shape.image_bytes());
  r.images.resize(shape.image_bytes());
  const uint8_t base = synthetic_pixel(actor, episode, step, 0);
  for (size_t i = 0, m = 0; i < r.images.size(); ++i, m = m == 250 ? 0 : m + 1)
    r.images[i] = static_cast<uint8_t>(base + m);  // == synthetic_pixel(actor, episode, step, i)
  const int pd = shape.proprio_dim < 0 ? 0 : shape.proprio_dim;
  r.proprio_dim = static_cast<int8_t>(pd);
  r.proprio.resize(pd);
  for (int j = 0; j < pd; ++j) r.proprio[j] = static_cast<float>(step) + 0.5f * j;
  return r;
}

bool check_synthetic_images(const uint8_t* images, size_t bytes, int32_t actor, int64_t episode, int32_t step) {
  for (size_t i = 0; i < bytes; ++i)
    if (images[i] != synthetic_pixel(actor, episode, step, i)) return false;
  return true;
}

}  // namespace lane::replay
