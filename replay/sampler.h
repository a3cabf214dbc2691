// Draws the tuple ids of one batch from a TupleIndex: demo_count(B, p_d) = ceil(B p_d) from the demo set, the rest
// from the online set, uniformly or proportionally to priority with importance weights
// (normalised by the batch maximum). With seq_len L >= 2 every draw becomes the window of L
// consecutive tuples around the drawn tuple (TupleIndex::window); a draw around which no window
// fits is drawn again. Pure given the engine passed in; not thread-safe.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "replay/tuple_index.h"

namespace lane::replay {

struct SampleSpec {
  int size = 128;  // tuples, or windows when seq_len >= 2
  double demo_fraction = 0;
  bool prioritized = false;
  double beta = 0.4;
  int seq_len = 1;
  // Windows: draws of one window after the first (each from the whole set, uniform or
  // proportional) before it is left out.
  int max_redraws = 32;
};

struct Sampled {
  std::vector<int64_t> ids;    // demo tuples (windows) first; windows window-major, in step order
  std::vector<float> weights;  // per tuple; 1 for uniform; a window's weight on each of its tuples
  int n_demo = 0;              // demo tuples (windows) drawn
  int seq_len = 1;
  int64_t redraws = 0;         // windows: draws around which no window fitted
  int missing = 0;             // windows left out after max_redraws (the batch is that much short)
};

// Empty when the index holds no tuple. With no online tuple every draw is a demo, with no demo
// none is. Windows: a window that did not fit in 1 + max_redraws draws is left out, so the batch
// may hold fewer than `size` windows (none when no episode has a run of L stored tuples).
Sampled sample_tuples(const TupleIndex& index, const SampleSpec& spec, std::mt19937_64& rng);

}  // namespace lane::replay
