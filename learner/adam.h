// The learner's optimizer is nn::Adam; this adds what a checkpoint needs: its moments and step
// count as bytes (nn serialization format: the "<param>.adam_m/v" tensors and "adam.t").
// Stateless helpers; the Adam is the caller's.
#pragma once

#include <cstdint>
#include <vector>

#include "core/nn/optim.h"

namespace lane::learner {

using Adam = nn::Adam<float>;

std::vector<uint8_t> save_adam(Adam& adam);
// Throws nn::FormatError when the bytes do not match this optimizer's parameters.
void load_adam(Adam& adam, const std::vector<uint8_t>& bytes);

}  // namespace lane::learner
