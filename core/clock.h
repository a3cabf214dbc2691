// Wall and monotonic clocks in the units the messages use. Thread-safe.
#pragma once

#include <chrono>
#include <cstdint>

namespace lane {

inline int64_t now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

inline double mono_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace lane
