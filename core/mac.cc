#include "core/mac.h"

#include <sodium.h>

#include <cctype>
#include <cstdlib>
#include <fstream>
#include <iterator>

namespace lane {
namespace {
void ensure_sodium() {
  static const bool ok = sodium_init() >= 0;
  if (!ok) throw MacKeyError("libsodium failed to initialise");
}
}  // namespace

MacKey MacKey::from_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw MacKeyError("key file '" + path + "' cannot be read");
  std::string s((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::array<uint8_t, 32> k{};
  std::string hex;
  for (char c : s)
    if (!std::isspace(static_cast<unsigned char>(c))) hex.push_back(c);
  bool all_hex = hex.size() == 64;
  for (char c : hex) all_hex = all_hex && std::isxdigit(static_cast<unsigned char>(c));
  if (all_hex) {
    for (size_t i = 0; i < 32; ++i) k[i] = static_cast<uint8_t>(std::stoi(hex.substr(2 * i, 2), nullptr, 16));
  } else if (s.size() == 32) {
    std::copy(s.begin(), s.end(), k.begin());
  } else {
    throw MacKeyError("key file '" + path + "' must hold 64 hex characters or 32 bytes");
  }
  return MacKey(k);
}

std::optional<MacKey> MacKey::load(const std::string& path) {
  if (!path.empty()) return from_file(path);
  const char* env = std::getenv("LANE_KEY_FILE");
  if (env && *env) return from_file(env);
  return std::nullopt;
}

MacKey MacKey::generate() {
  ensure_sodium();
  std::array<uint8_t, 32> k{};
  crypto_auth_keygen(k.data());
  return MacKey(k);
}

std::string MacKey::hex() const {
  static const char* d = "0123456789abcdef";
  std::string s;
  for (uint8_t b : key_) {
    s.push_back(d[b >> 4]);
    s.push_back(d[b & 15]);
  }
  return s;
}

std::vector<uint8_t> MacKey::sign(const uint8_t* data, size_t size) const {
  ensure_sodium();
  static_assert(crypto_auth_BYTES == kMacBytes && crypto_auth_KEYBYTES == 32);
  std::vector<uint8_t> mac(kMacBytes);
  crypto_auth(mac.data(), data, size, key_.data());
  return mac;
}

bool MacKey::verify(const uint8_t* data, size_t size, const uint8_t* mac, size_t mac_size) const {
  ensure_sodium();
  if (mac_size != kMacBytes) return false;
  return crypto_auth_verify(mac, data, size, key_.data()) == 0;
}

}  // namespace lane
