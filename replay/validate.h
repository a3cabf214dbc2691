// Checks a decoded step record before it may enter the store: image size consistent with its
// header and with the store's shape, finite numbers, sane key and action size. Pure, thread-safe.
#pragma once

#include <cstdint>

#include "lane/transition_t.hpp"

namespace lane::replay {

// Shape every stored record shares; a field < 0 is taken from the first accepted record.
struct RecordShape {
  int n_cameras = 2;
  int height = 64;
  int width = 64;
  int action_dim = 7;
  int proprio_dim = -1;
  bool complete() const { return n_cameras >= 0 && height >= 0 && width >= 0 && action_dim >= 0 && proprio_dim >= 0; }
  size_t image_bytes() const { return size_t(n_cameras) * height * width * 3; }
};

enum class Reject { kNone, kImageSize, kNonFinite, kActionDim, kProprioDim, kBadKey };
const char* reject_name(Reject r);

Reject validate_record(const transition_t& r, const RecordShape& shape);
// Fills the unset (< 0) fields of shape from an accepted record.
void adopt_shape(RecordShape& shape, const transition_t& r);

}  // namespace lane::replay
