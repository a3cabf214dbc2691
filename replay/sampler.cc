#include "replay/sampler.h"

#include <algorithm>

#include "replay/per_math.h"

namespace lane::replay {

namespace {

// k draws (tuples or windows) from one set, appended to out.
void draw(const TupleIndex& index, const TupleSet& set, int k, const SampleSpec& spec, std::mt19937_64& rng,
          Sampled& out, std::vector<int64_t>& window) {
  if (k <= 0 || set.size() == 0) return;
  const int L = std::max(1, spec.seq_len);
  std::uniform_int_distribution<size_t> pick(0, set.size() - 1);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double total = set.tree().total();
  const double seg = total / k;  // PER, stratified: one draw per equal-mass segment
  // One draw: uniform, or proportional within segment `stratum` of the tree's mass (< 0: all).
  auto one = [&](int stratum, float* w) {
    if (!spec.prioritized) {
      *w = 1.0f;
      return set.id_at(pick(rng));
    }
    double u = stratum >= 0 ? (stratum + unit(rng)) * seg : unit(rng) * total;
    u = std::min(u, std::nextafter(total, 0.0));
    size_t slot = std::min(set.tree().find(u), set.size() - 1);
    *w = static_cast<float>(per_weight(set.tree().get(slot), total, static_cast<double>(set.size()), spec.beta));
    return set.id_at(slot);
  };
  for (int j = 0; j < k; ++j) {
    float w = 1.0f;
    int64_t id = one(j, &w);
    if (L == 1) {
      out.ids.push_back(id);
      out.weights.push_back(w);
      continue;
    }
    // A redraw is from the whole set: over all draws, tuples are then drawn uniformly (or in
    // proportion to priority) among those a window fits around.
    bool fits = index.window(id, L, &window);
    for (int r = 0; !fits && r < spec.max_redraws; ++r) {
      ++out.redraws;
      id = one(-1, &w);
      fits = index.window(id, L, &window);
    }
    if (!fits) {
      ++out.redraws;
      ++out.missing;
      continue;
    }
    out.ids.insert(out.ids.end(), window.begin(), window.end());
    out.weights.insert(out.weights.end(), window.size(), w);
    window.clear();
  }
}

}  // namespace

Sampled sample_tuples(const TupleIndex& index, const SampleSpec& spec, std::mt19937_64& rng) {
  Sampled out;
  out.seq_len = std::max(1, spec.seq_len);
  const TupleSet& demos = index.demo_set();
  const TupleSet& online = index.online_set();
  if (spec.size <= 0 || (demos.size() == 0 && online.size() == 0)) return out;
  int n_demo = demo_count(spec.size, spec.demo_fraction);
  if (demos.size() == 0) n_demo = 0;
  if (online.size() == 0) n_demo = spec.size;
  out.ids.reserve(size_t(spec.size) * size_t(out.seq_len));
  out.weights.reserve(out.ids.capacity());
  std::vector<int64_t> window;
  window.reserve(size_t(out.seq_len));
  draw(index, demos, n_demo, spec, rng, out, window);
  out.n_demo = static_cast<int>(out.ids.size() / size_t(out.seq_len));
  draw(index, online, spec.size - n_demo, spec, rng, out, window);
  if (spec.prioritized && !out.weights.empty()) {
    float mx = *std::max_element(out.weights.begin(), out.weights.end());
    if (mx > 0)
      for (float& w : out.weights) w /= mx;
  }
  return out;
}

}  // namespace lane::replay
