// A replay batch of windows (core/bus/batch_codec.h, seq_len = H: element j of window i at index
// i H + j) turned into the TD-MPC learner's SeqBatch: s_t of window i is element t's o for
// t < H and element H-1's o' for t = H; a_t, r_t (r_dense = r + bonus, as SAC's), 1 - terminal_t
// and the window's importance weight (its first element's). Validated as from_batch() validates
// single tuples (shapes against the spec, NaN/Inf, action range), plus the window length; a bad
// batch is refused with one line, never trained on. Pure, thread-safe.
#pragma once

#include <string>

#include "core/bus/batch_codec.h"
#include "learner/tdmpc_agent.h"

namespace lane::learner {

// Returns false and sets *why when b cannot be used with `spec` at horizon H.
bool from_window_batch(const Batch& b, const TdmpcSpec& spec, int horizon, SeqBatch& out, std::string* why);

}  // namespace lane::learner
