// The checkpoint layout both learners' agents (SacAgent, TdmpcAgent) share: u32 magic | u32
// version | length-prefixed blocks (u64 n | n bytes): the parameters, one block per optimizer,
// the two update counters, the RNG as text. decode_agent_state parses and checks everything
// before the caller touches its agent; it throws nn::FormatError starting with `what`. Pure.
#pragma once

#include <cstdint>
#include <cstring>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "core/nn/serialize.h"

namespace lane::learner {

struct AgentState {
  std::vector<uint8_t> params;              // nn::serialize_params of every tensor
  std::vector<std::vector<uint8_t>> adams;  // save_adam of each optimizer, in the agent's order
  int64_t updates = 0, bc_updates = 0;
  std::mt19937 rng;
};

inline void put_block(std::vector<uint8_t>& out, const std::vector<uint8_t>& b) {
  const uint64_t n = b.size();
  const auto* len = reinterpret_cast<const uint8_t*>(&n);
  out.insert(out.end(), len, len + 8);
  out.insert(out.end(), b.begin(), b.end());
}

inline std::vector<uint8_t> get_block(const std::vector<uint8_t>& in, size_t& at, const std::string& what) {
  uint64_t n;
  if (in.size() < at || in.size() - at < 8) throw nn::FormatError(what + ": truncated");
  std::memcpy(&n, in.data() + at, 8);
  at += 8;
  if (n > in.size() - at) throw nn::FormatError(what + ": truncated block");
  std::vector<uint8_t> b(in.begin() + long(at), in.begin() + long(at + n));
  at += size_t(n);
  return b;
}

inline std::vector<uint8_t> encode_agent_state(uint32_t magic, uint32_t version, const AgentState& s) {
  std::vector<uint8_t> out(8);
  std::memcpy(out.data(), &magic, 4);
  std::memcpy(out.data() + 4, &version, 4);
  put_block(out, s.params);
  for (const auto& a : s.adams) put_block(out, a);
  std::vector<uint8_t> counters(16);
  std::memcpy(counters.data(), &s.updates, 8);
  std::memcpy(counters.data() + 8, &s.bc_updates, 8);
  put_block(out, counters);
  std::ostringstream rs;
  rs << s.rng;
  const std::string r = rs.str();
  put_block(out, std::vector<uint8_t>(r.begin(), r.end()));
  return out;
}

inline AgentState decode_agent_state(const std::vector<uint8_t>& in, uint32_t magic, uint32_t version,
                                     size_t n_adams, const std::string& what) {
  uint32_t m = 0, v = 0;
  if (in.size() < 8) throw nn::FormatError(what + ": truncated");
  std::memcpy(&m, in.data(), 4);
  std::memcpy(&v, in.data() + 4, 4);
  if (m != magic || v != version) throw nn::FormatError(what + ": bad magic or version");
  size_t at = 8;
  AgentState s;
  s.params = get_block(in, at, what);
  for (size_t i = 0; i < n_adams; ++i) s.adams.push_back(get_block(in, at, what));
  const std::vector<uint8_t> counters = get_block(in, at, what);
  if (counters.size() != 16) throw nn::FormatError(what + ": bad counters");
  std::memcpy(&s.updates, counters.data(), 8);
  std::memcpy(&s.bc_updates, counters.data() + 8, 8);
  const std::vector<uint8_t> r = get_block(in, at, what);
  std::istringstream rs(std::string(r.begin(), r.end()));
  rs >> s.rng;
  if (rs.fail()) throw nn::FormatError(what + ": bad RNG state");
  return s;
}

}  // namespace lane::learner
