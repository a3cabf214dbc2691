// Draws the tuple ids of one batch from a TupleIndex: demo_count(B, p_d) = ceil(B p_d) from the demo set, the rest
// from the online set, uniformly or proportionally to priority with importance weights
// (normalised by the batch maximum). Pure given the engine passed in; not thread-safe.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "replay/tuple_index.h"

namespace lane::replay {

struct SampleSpec {
  int size = 128;
  double demo_fraction = 0;
  bool prioritized = false;
  double beta = 0.4;
};

struct Sampled {
  std::vector<int64_t> ids;    // demo tuples first
  std::vector<float> weights;  // 1 for uniform
  int n_demo = 0;
};

// Empty when the index holds no tuple. With no online tuple every draw is a demo, with no demo
// none is.
Sampled sample_tuples(const TupleIndex& index, const SampleSpec& spec, std::mt19937_64& rng);

}  // namespace lane::replay
