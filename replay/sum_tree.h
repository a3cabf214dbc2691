// Sum tree over non-negative leaf weights for prioritized replay (Schaul et al. 2016): O(log n)
// update and prefix-sum search; grows by doubling. Value type, not thread-safe.
#pragma once

#include <cstddef>
#include <vector>

namespace lane::replay {

class SumTree {
 public:
  void set(size_t leaf, double value);
  double get(size_t leaf) const { return leaf < cap_ ? tree_[cap_ + leaf] : 0.0; }
  double total() const { return cap_ ? tree_[1] : 0.0; }
  // Largest leaf i with prefix(i) <= u < prefix(i) + value(i); u is clamped into [0, total).
  // Only leaves with value > 0 are returned (leaves must exist: total() > 0).
  size_t find(double u) const;
  size_t capacity() const { return cap_; }

 private:
  void grow(size_t need);
  size_t cap_ = 0;            // leaves, power of two
  std::vector<double> tree_;  // 1-based heap; leaves at [cap_, 2 cap_)
};

}  // namespace lane::replay
