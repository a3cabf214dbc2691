#include "core/bus/mac.h"

#include <fcntl.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace lane {
namespace {
void ensure_sodium() {
  static const bool ok = sodium_init() >= 0;
  if (!ok) throw MacKeyError("libsodium failed to initialise");
}
}  // namespace

MacKey MacKey::from_file(const std::string& path) {
  // Opened once, not through a symlink; owner and mode checked on the open file (no window
  // between the check and the read).
  const int fd = ::open(path.c_str(), O_RDONLY | O_NOFOLLOW | O_CLOEXEC | O_NOCTTY);
  if (fd < 0)
    throw MacKeyError("key file '" + path + "' cannot be opened (" +
                      (errno == ELOOP ? std::string("a symlink: refused") : std::string(std::strerror(errno))) + ")");
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) throw MacKeyError("key file '" + path + "' is not a regular file");
  if (st.st_uid != ::geteuid())
    throw MacKeyError("key file '" + path + "' is owned by uid " + std::to_string(st.st_uid) + ", not by this user");
  if (st.st_mode & 077)
    throw MacKeyError("key file '" + path + "' is readable or writable by others (chmod 600 '" + path + "')");
  if (st.st_size > 4096) throw MacKeyError("key file '" + path + "' must hold 64 hex characters or 32 bytes");
  std::string s(static_cast<size_t>(st.st_size), '\0');
  size_t got = 0;
  while (got < s.size()) {
    const ssize_t n = ::read(fd, s.data() + got, s.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    got += static_cast<size_t>(n);
  }
  s.resize(got);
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

MacKey MacKey::for_run(const std::string& run_id) const {
  ensure_sodium();
  static const char kContext[] = "lane-lcm run key v1";
  std::string msg(kContext, sizeof(kContext));  // with its NUL: the context ends before the id
  msg += run_id;
  std::array<uint8_t, 32> k{};
  crypto_generichash(k.data(), k.size(), reinterpret_cast<const uint8_t*>(msg.data()), msg.size(), key_.data(),
                     key_.size());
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
  randombytes_buf(k.data(), k.size());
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

Nonce MacKey::fresh_nonce() {
  ensure_sodium();
  Nonce n{};
  randombytes_buf(n.data(), n.size());
  return n;
}

Mac MacKey::tag(const uint8_t* nonce, std::initializer_list<ByteSpan> parts) const {
  ensure_sodium();
  static_assert(crypto_stream_xchacha20_KEYBYTES == 32 && crypto_stream_xchacha20_NONCEBYTES == kNonceBytes &&
                crypto_onetimeauth_poly1305_KEYBYTES == 32 && crypto_onetimeauth_poly1305_BYTES == kMacBytes);
  // The one-time Poly1305 key: the first 32 bytes of the XChaCha20 keystream of (key, nonce).
  uint8_t otk[crypto_onetimeauth_poly1305_KEYBYTES];
  crypto_stream_xchacha20(otk, sizeof otk, nonce, key_.data());
  crypto_onetimeauth_poly1305_state st;
  crypto_onetimeauth_poly1305_init(&st, otk);
  for (const ByteSpan& p : parts)
    crypto_onetimeauth_poly1305_update(&st, static_cast<const uint8_t*>(p.data), p.size);
  Mac mac{};
  crypto_onetimeauth_poly1305_final(&st, mac.data());
  sodium_memzero(otk, sizeof otk);
  return mac;
}

bool MacKey::check(const uint8_t* nonce, std::initializer_list<ByteSpan> parts, const uint8_t* mac) const {
  Mac want = tag(nonce, parts);
  return sodium_memcmp(want.data(), mac, kMacBytes) == 0;
}

}  // namespace lane
