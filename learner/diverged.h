// The error every learner agent throws when a loss turns non-finite (what changed before it is
// each agent's header's to say); the service keeps the last good checkpoint and stops.
#pragma once

#include <stdexcept>

namespace lane::learner {

struct DivergedError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace lane::learner
