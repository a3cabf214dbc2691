// Message authentication (libsodium crypto_auth, HMAC-SHA-512-256) for weights and control.
// A key is 32 bytes, read from a file holding 64 hex characters (or 32 raw bytes). Immutable
// after construction, so thread-safe.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace lane {

inline constexpr size_t kMacBytes = 32;

struct MacKeyError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class MacKey {
 public:
  explicit MacKey(const std::array<uint8_t, 32>& bytes) : key_(bytes) {}
  // Throws MacKeyError with a one-line reason when the file is missing or malformed.
  static MacKey from_file(const std::string& path);
  // `path` when non-empty, else $LANE_KEY_FILE when set, else no key (messages unsigned).
  static std::optional<MacKey> load(const std::string& path);
  static MacKey generate();
  std::string hex() const;

  std::vector<uint8_t> sign(const uint8_t* data, size_t size) const;
  bool verify(const uint8_t* data, size_t size, const uint8_t* mac, size_t mac_size) const;

 private:
  std::array<uint8_t, 32> key_;
};

}  // namespace lane
