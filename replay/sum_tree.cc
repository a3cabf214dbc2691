#include "replay/sum_tree.h"

#include <algorithm>

namespace lane::replay {

void SumTree::grow(size_t need) {
  size_t cap = std::max<size_t>(cap_, 1);
  while (cap < need) cap *= 2;
  if (cap == cap_) return;
  std::vector<double> t(2 * cap, 0.0);
  for (size_t i = 0; i < cap_; ++i) t[cap + i] = tree_[cap_ + i];
  for (size_t i = cap - 1; i >= 1; --i) t[i] = t[2 * i] + t[2 * i + 1];
  tree_.swap(t);
  cap_ = cap;
}

void SumTree::set(size_t leaf, double value) {
  if (leaf >= cap_) grow(leaf + 1);
  size_t i = cap_ + leaf;
  tree_[i] = value;
  for (i /= 2; i >= 1; i /= 2) tree_[i] = tree_[2 * i] + tree_[2 * i + 1];
}

size_t SumTree::find(double u) const {
  u = std::max(0.0, u);
  size_t i = 1;
  while (i < cap_) {
    double left = tree_[2 * i];
    if (u < left || tree_[2 * i + 1] <= 0.0) {
      i = 2 * i;
    } else {
      u -= left;
      i = 2 * i + 1;
    }
  }
  return i - cap_;
}

}  // namespace lane::replay
