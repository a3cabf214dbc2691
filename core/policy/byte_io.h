// Little-endian POD fields of the payloads that carry networks (LANE_POLICY's "LNPL", TD-MPC's
// "LNTM"): appending, and a bounds-checked reader that throws nn::FormatError naming the payload.
// Header-only, stateless apart from the reader's position; not thread-safe per reader.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "core/nn/serialize.h"

namespace lane {

template <class V>
void put_pod(std::vector<uint8_t>& out, V v) {
  const size_t at = out.size();
  out.resize(at + sizeof v);
  std::memcpy(out.data() + at, &v, sizeof v);
}

struct ByteReader {
  const uint8_t* p;
  size_t n;
  const char* what;  // "policy", "tdmpc model": the start of every error message
  size_t at = 0;
  template <class V>
  V get() {
    V v;
    if (sizeof v > n - at) throw nn::FormatError(std::string(what) + ": truncated payload at byte " + std::to_string(at));
    std::memcpy(&v, p + at, sizeof v);
    at += sizeof v;
    return v;
  }
};

}  // namespace lane
