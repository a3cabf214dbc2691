// A replay batch prepared for one SAC update: cameras stacked to HWC uint8, per-tuple vectors as
// (features, batch) float matrices, plus its validation. from_batch() rejects (and explains) a
// batch whose shapes disagree with the learner's spec or that holds NaN/Inf, so a bad batch is
// dropped, never trained on. Plain value type; functions are pure and thread-safe.
#pragma once

#include <string>
#include <vector>

#include "core/bus/batch_codec.h"
#include "core/nn/tensor.h"
#include "core/policy/policy.h"

namespace lane::learner {

struct TrainBatch {
  int size = 0;
  std::vector<uint8_t> obs, next_obs;  // size x H x W x (3 cams), HWC (empty when from state)
  nn::Matf proprio, next_proprio;      // (proprio_dim, size)
  nn::Matf action;                     // (action_dim, size), in [-1, 1]
  nn::Matf reward;                     // (1, size) r_dense = r + bonus (Eq. 13), as the replay delivers
  nn::Matf not_done;                   // (1, size) 1 - terminal; time-limit ends bootstrap
  nn::Matf weight;                     // (1, size) PER importance weights (1 when uniform)
  std::vector<int64_t> ids;            // tuple ids (PER priority updates)
  int demos = 0;
  double mean_bonus = 0;
};

// Returns false and sets *why (one line) when b cannot be used with `spec`.
bool from_batch(const Batch& b, const PolicySpec& spec, TrainBatch& out, std::string* why);

}  // namespace lane::learner
