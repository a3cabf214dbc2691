#include "replay/sampler.h"

#include <algorithm>

#include "replay/per_math.h"

namespace lane::replay {

namespace {

void draw(const TupleSet& set, int k, bool prioritized, double beta, std::mt19937_64& rng, Sampled& out) {
  if (k <= 0 || set.size() == 0) return;
  if (!prioritized) {
    std::uniform_int_distribution<size_t> pick(0, set.size() - 1);
    for (int j = 0; j < k; ++j) {
      out.ids.push_back(set.id_at(pick(rng)));
      out.weights.push_back(1.0f);
    }
    return;
  }
  const double total = set.tree().total();
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double seg = total / k;  // stratified: one draw per equal-mass segment
  for (int j = 0; j < k; ++j) {
    double u = std::min((j + unit(rng)) * seg, std::nextafter(total, 0.0));
    size_t slot = std::min(set.tree().find(u), set.size() - 1);
    double leaf = set.tree().get(slot);
    out.ids.push_back(set.id_at(slot));
    out.weights.push_back(static_cast<float>(per_weight(leaf, total, static_cast<double>(set.size()), beta)));
  }
}

}  // namespace

Sampled sample_tuples(const TupleIndex& index, const SampleSpec& spec, std::mt19937_64& rng) {
  Sampled out;
  const TupleSet& demos = index.demo_set();
  const TupleSet& online = index.online_set();
  if (spec.size <= 0 || (demos.size() == 0 && online.size() == 0)) return out;
  int n_demo = demo_count(spec.size, spec.demo_fraction);
  if (demos.size() == 0) n_demo = 0;
  if (online.size() == 0) n_demo = spec.size;
  out.ids.reserve(spec.size);
  out.weights.reserve(spec.size);
  draw(demos, n_demo, spec.prioritized, spec.beta, rng, out);
  draw(online, spec.size - n_demo, spec.prioritized, spec.beta, rng, out);
  out.n_demo = n_demo;
  if (spec.prioritized) {
    float mx = *std::max_element(out.weights.begin(), out.weights.end());
    if (mx > 0)
      for (float& w : out.weights) w /= mx;
  }
  return out;
}

}  // namespace lane::replay
