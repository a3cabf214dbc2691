#include "learner/trainer.h"

#include <cmath>

namespace lane::learner {

void MetricWindow::add(const std::string& name, double v) {
  for (size_t i = 0; i < names_.size(); ++i)
    if (names_[i] == name) {
      sum_[i] += v;
      ++n_[i];
      return;
    }
}

std::vector<std::pair<std::string, double>> MetricWindow::averages() const {
  std::vector<std::pair<std::string, double>> out;
  out.reserve(names_.size());
  for (size_t i = 0; i < names_.size(); ++i) out.emplace_back(names_[i], n_[i] > 0 ? sum_[i] / n_[i] : std::nan(""));
  return out;
}

void MetricWindow::clear() {
  std::fill(sum_.begin(), sum_.end(), 0.0);
  std::fill(n_.begin(), n_.end(), 0);
}

}  // namespace lane::learner
