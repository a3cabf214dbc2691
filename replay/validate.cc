#include "replay/validate.h"

#include <cmath>

namespace lane::replay {

const char* reject_name(Reject r) {
  switch (r) {
    case Reject::kNone: return "none";
    case Reject::kImageSize: return "image_size";
    case Reject::kNonFinite: return "non_finite";
    case Reject::kActionDim: return "action_dim";
    case Reject::kProprioDim: return "proprio_dim";
    case Reject::kBadKey: return "bad_key";
  }
  return "unknown";
}

Reject validate_record(const transition_t& r, const RecordShape& s) {
  if (r.step < 0 || r.episode_id < 0 || r.record_seq < 0) return Reject::kBadKey;
  const int64_t want = int64_t(r.n_cameras) * r.height * r.width * 3;
  if (r.n_cameras <= 0 || r.height <= 0 || r.width <= 0 || r.image_bytes != want ||
      static_cast<int64_t>(r.images.size()) != want)
    return Reject::kImageSize;
  if ((s.n_cameras >= 0 && r.n_cameras != s.n_cameras) || (s.height >= 0 && r.height != s.height) ||
      (s.width >= 0 && r.width != s.width))
    return Reject::kImageSize;
  if (r.action_dim != static_cast<int>(r.action.size()) || (s.action_dim >= 0 && r.action_dim != s.action_dim))
    return Reject::kActionDim;
  if (r.proprio_dim != static_cast<int>(r.proprio.size()) || (s.proprio_dim >= 0 && r.proprio_dim != s.proprio_dim))
    return Reject::kProprioDim;
  if (!std::isfinite(r.reward)) return Reject::kNonFinite;
  for (float a : r.action)
    if (!std::isfinite(a)) return Reject::kNonFinite;
  for (float p : r.proprio)
    if (!std::isfinite(p)) return Reject::kNonFinite;
  return Reject::kNone;
}

void adopt_shape(RecordShape& s, const transition_t& r) {
  if (s.n_cameras < 0) s.n_cameras = r.n_cameras;
  if (s.height < 0) s.height = r.height;
  if (s.width < 0) s.width = r.width;
  if (s.action_dim < 0) s.action_dim = r.action_dim;
  if (s.proprio_dim < 0) s.proprio_dim = r.proprio_dim;
}

}  // namespace lane::replay
