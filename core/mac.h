// Message authentication for the bus: keyed BLAKE2b-256 (libsodium crypto_generichash with a
// 32-byte key; 660 MB/s here against 180 MB/s for HMAC-SHA-512-256: docs/SECURITY.md). A key
// is 32 bytes, read from a file holding 64 hex characters (or 32 raw bytes) that only its owner
// may read. Immutable after construction, so thread-safe.
#pragma once

#include <array>
#include <cstdint>
#include <initializer_list>
#include <optional>
#include <stdexcept>
#include <string>

namespace lane {

inline constexpr size_t kMacBytes = 32;
using Mac = std::array<uint8_t, kMacBytes>;

struct MacKeyError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// A byte range that a MAC covers; a MAC covers the concatenation of its parts.
struct ByteSpan {
  const void* data;
  size_t size;
};

class MacKey {
 public:
  explicit MacKey(const std::array<uint8_t, 32>& bytes) : key_(bytes) {}
  // Throws MacKeyError with a one-line reason when the file is missing, malformed, or readable
  // or writable by its group or others.
  static MacKey from_file(const std::string& path);
  // `path` when non-empty, else $LANE_KEY_FILE when set, else no key (messages unsigned).
  static std::optional<MacKey> load(const std::string& path);
  static MacKey generate();
  std::string hex() const;

  Mac tag(std::initializer_list<ByteSpan> parts) const;
  // Constant-time comparison of `mac` (kMacBytes) with the tag of `parts`.
  bool check(std::initializer_list<ByteSpan> parts, const uint8_t* mac) const;

 private:
  std::array<uint8_t, 32> key_;
};

}  // namespace lane
