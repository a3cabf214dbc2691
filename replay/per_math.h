// The sampling formulas of the replay, as pure functions (unit-tested on hand numbers):
// prioritized replay (Schaul et al. 2016, Eq. 1 and the IS weights), the demo count of a batch
// (core/demo_count.h) and MoDem's linearly annealed demo fraction. Thread-safe.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "core/demo_count.h"

namespace lane::replay {

// p_i^alpha with p_i = |delta_i| + eps (proportional variant).
inline double per_leaf(double td_abs, double alpha, double eps) { return std::pow(std::fabs(td_abs) + eps, alpha); }

// w_i = (N * P(i))^-beta with P(i) = leaf_i / total (before normalising by the batch max).
inline double per_weight(double leaf, double total, double n, double beta) {
  return std::pow(n * (leaf / total), -beta);
}

// MoDem: p_d(t) = p0 + (p1 - p0) * min(1, t / T); T <= 0 means p1.
inline double annealed_fraction(double p0, double p1, int64_t t, int64_t T) {
  if (T <= 0) return p1;
  double f = std::min(1.0, std::max(0.0, static_cast<double>(t) / static_cast<double>(T)));
  return p0 + (p1 - p0) * f;
}

}  // namespace lane::replay
