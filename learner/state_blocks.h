// Length-prefixed byte blocks of the learners' checkpoint states (SacAgent, TdmpcAgent):
// u64 n | n bytes, appended / read in order. Pure functions; get_block throws nn::FormatError
// (naming `what`) on a truncated buffer.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "core/nn/serialize.h"

namespace lane::learner {

inline void put_block(std::vector<uint8_t>& out, const std::vector<uint8_t>& b) {
  uint64_t n = b.size();
  size_t at = out.size();
  out.resize(at + 8 + b.size());
  std::memcpy(out.data() + at, &n, 8);
  if (n) std::memcpy(out.data() + at + 8, b.data(), b.size());
}

inline std::vector<uint8_t> get_block(const std::vector<uint8_t>& in, size_t& at, const char* what = "learner state") {
  uint64_t n;
  if (in.size() < at || in.size() - at < 8) throw nn::FormatError(std::string(what) + ": truncated");
  std::memcpy(&n, in.data() + at, 8);
  at += 8;
  if (n > in.size() - at) throw nn::FormatError(std::string(what) + ": truncated block");
  std::vector<uint8_t> b(in.begin() + long(at), in.begin() + long(at + n));
  at += size_t(n);
  return b;
}

}  // namespace lane::learner
