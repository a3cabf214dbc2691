#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

#include "core/mac.h"

namespace lane {
namespace {

std::string write_file(const std::string& name, const std::string& content) {
  std::string p = ::testing::TempDir() + name;
  std::ofstream(p, std::ios::binary) << content;
  return p;
}

TEST(Mac, AcceptsGenuineRejectsTamperedAndWrongKey) {
  MacKey k = MacKey::generate();
  std::vector<uint8_t> msg = {1, 2, 3, 4, 5};
  auto mac = k.sign(msg.data(), msg.size());
  ASSERT_EQ(mac.size(), kMacBytes);
  EXPECT_TRUE(k.verify(msg.data(), msg.size(), mac.data(), mac.size()));
  msg[2] ^= 1;
  EXPECT_FALSE(k.verify(msg.data(), msg.size(), mac.data(), mac.size()));
  msg[2] ^= 1;
  auto bad = mac;
  bad[0] ^= 1;
  EXPECT_FALSE(k.verify(msg.data(), msg.size(), bad.data(), bad.size()));
  EXPECT_FALSE(k.verify(msg.data(), msg.size(), mac.data(), 16));  // truncated MAC
  MacKey other = MacKey::generate();
  EXPECT_FALSE(other.verify(msg.data(), msg.size(), mac.data(), mac.size()));
}

TEST(Mac, KnownVector) {
  // HMAC-SHA-512-256 with key 0x00..0x1f over "lane": the first 32 bytes of HMAC-SHA-512,
  // checked with: python3 -c "import hmac,hashlib;print(hmac.new(bytes(range(32)),b'lane',hashlib.sha512).hexdigest()[:64])"
  std::array<uint8_t, 32> kb{};
  for (int i = 0; i < 32; ++i) kb[i] = static_cast<uint8_t>(i);
  MacKey k(kb);
  const std::string m = "lane";
  auto mac = k.sign(reinterpret_cast<const uint8_t*>(m.data()), m.size());
  static const char* d = "0123456789abcdef";
  std::string hex;
  for (uint8_t b : mac) {
    hex.push_back(d[b >> 4]);
    hex.push_back(d[b & 15]);
  }
  EXPECT_EQ(hex, "21405c0c098394e1338e85589795456fcc49664895b1d8cd6eb26b34e9708750");
}

TEST(Mac, KeyFiles) {
  MacKey k = MacKey::generate();
  auto hex_path = write_file("k.hex", k.hex() + "\n");
  MacKey from_hex = MacKey::from_file(hex_path);
  std::vector<uint8_t> msg = {9, 9};
  auto mac = k.sign(msg.data(), msg.size());
  EXPECT_TRUE(from_hex.verify(msg.data(), msg.size(), mac.data(), mac.size()));
  EXPECT_THROW(MacKey::from_file(write_file("short.hex", "abcd")), MacKeyError);
  EXPECT_THROW(MacKey::from_file("/nonexistent/key"), MacKeyError);
  ::unsetenv("LANE_KEY_FILE");
  EXPECT_FALSE(MacKey::load("").has_value());
  ::setenv("LANE_KEY_FILE", hex_path.c_str(), 1);
  EXPECT_TRUE(MacKey::load("").has_value());
  ::unsetenv("LANE_KEY_FILE");
}

}  // namespace
}  // namespace lane
