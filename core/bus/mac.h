// Message authentication for the bus: Poly1305 under a one-time key drawn from XChaCha20 with
// the bus key and a random 24-byte nonce per message (the construction of libsodium's
// crypto_secretbox_xchacha20poly1305, here over bytes that stay in clear): 3.6 GB/s here
// against 0.6 GB/s for keyed BLAKE2b-256 (docs/SECURITY.md). A key is 32 bytes, read from a
// file holding 64 hex characters (or 32 raw bytes) that only its owner may read. Immutable
// after construction, so thread-safe.
#pragma once

#include <array>
#include <cstdint>
#include <initializer_list>
#include <optional>
#include <stdexcept>
#include <string>

#include "core/config.h"

namespace lane {

inline constexpr size_t kNonceBytes = 24;  // XChaCha20 nonce: random per message, never reused
inline constexpr size_t kMacBytes = 16;    // Poly1305 tag
using Nonce = std::array<uint8_t, kNonceBytes>;
using Mac = std::array<uint8_t, kMacBytes>;

struct MacKeyError : UsageError {
  using UsageError::UsageError;
};

// A byte range that a MAC covers; a MAC covers the concatenation of its parts.
struct ByteSpan {
  const void* data;
  size_t size;
};

class MacKey {
 public:
  explicit MacKey(const std::array<uint8_t, 32>& bytes) : key_(bytes) {}
  // Throws MacKeyError with a one-line reason when the file is missing, a symlink, not a regular
  // file, owned by another user, readable or writable by its group or others, or malformed.
  // Opened once (O_NOFOLLOW); the checks are on the open file.
  static MacKey from_file(const std::string& path);
  // `path` when non-empty, else $LANE_KEY_FILE when set, else no key (messages unsigned).
  static std::optional<MacKey> load(const std::string& path);
  static MacKey generate();
  // The key of one run: BLAKE2b-256 keyed with this key over a fixed context and `run_id`, so
  // that with one key file reused across runs, a message of one run never verifies in another.
  MacKey for_run(const std::string& run_id) const;
  std::string hex() const;

  // 24 random bytes (libsodium's CSPRNG): the nonce of one message.
  static Nonce fresh_nonce();
  // The tag of `parts` under the one-time key of `nonce` (kNonceBytes). A nonce must tag one
  // message only: two messages under one nonce let their holder forge others.
  Mac tag(const uint8_t* nonce, std::initializer_list<ByteSpan> parts) const;
  // Constant-time comparison of `mac` (kMacBytes) with the tag of `parts` under `nonce`.
  bool check(const uint8_t* nonce, std::initializer_list<ByteSpan> parts, const uint8_t* mac) const;

 private:
  std::array<uint8_t, 32> key_;
};

}  // namespace lane
