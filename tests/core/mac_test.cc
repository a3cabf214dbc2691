// MacKey: keyed BLAKE2b-256 over byte ranges, key files (hex or raw, refused when others may
// read them), $LANE_KEY_FILE.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cstdlib>
#include <fstream>

#include "core/mac.h"

namespace lane {
namespace {

std::string write_file(const std::string& name, const std::string& content, mode_t mode = 0600) {
  std::string p = ::testing::TempDir() + name;
  std::ofstream(p, std::ios::binary) << content;
  ::chmod(p.c_str(), mode);
  return p;
}

std::string hex(const Mac& m) {
  static const char* d = "0123456789abcdef";
  std::string s;
  for (uint8_t b : m) {
    s.push_back(d[b >> 4]);
    s.push_back(d[b & 15]);
  }
  return s;
}

TEST(Mac, AcceptsGenuineRejectsTamperedAndWrongKey) {
  MacKey k = MacKey::generate();
  std::vector<uint8_t> msg = {1, 2, 3, 4, 5};
  Mac mac = k.tag({{msg.data(), msg.size()}});
  EXPECT_TRUE(k.check({{msg.data(), msg.size()}}, mac.data()));
  msg[2] ^= 1;
  EXPECT_FALSE(k.check({{msg.data(), msg.size()}}, mac.data()));
  msg[2] ^= 1;
  Mac bad = mac;
  bad[31] ^= 1;
  EXPECT_FALSE(k.check({{msg.data(), msg.size()}}, bad.data()));
  EXPECT_FALSE(MacKey::generate().check({{msg.data(), msg.size()}}, mac.data()));
}

TEST(Mac, KnownVectorAndPartsConcatenate) {
  // Keyed BLAKE2b-256, key 0x00..0x1f, over "lane"; checked with:
  // python3 -c "import hashlib;print(hashlib.blake2b(b'lane',key=bytes(range(32)),digest_size=32).hexdigest())"
  std::array<uint8_t, 32> kb{};
  for (int i = 0; i < 32; ++i) kb[i] = static_cast<uint8_t>(i);
  MacKey k(kb);
  EXPECT_EQ(hex(k.tag({{"lane", 4}})), "3fc132b5d6acf03bdbd71f5009eab8f4a7a78924ea68edfdb32b31bbf44d0c26");
  EXPECT_EQ(hex(k.tag({{"la", 2}, {"", 0}, {"ne", 2}})), hex(k.tag({{"lane", 4}})));
}

TEST(Mac, KeyFiles) {
  MacKey k = MacKey::generate();
  auto hex_path = write_file("k.hex", k.hex() + "\n");
  MacKey from_hex = MacKey::from_file(hex_path);
  std::vector<uint8_t> msg = {9, 9};
  EXPECT_TRUE(from_hex.check({{msg.data(), msg.size()}}, k.tag({{msg.data(), msg.size()}}).data()));
  EXPECT_THROW(MacKey::from_file(write_file("short.hex", "abcd")), MacKeyError);
  EXPECT_THROW(MacKey::from_file("/nonexistent/key"), MacKeyError);
  ::unsetenv("LANE_KEY_FILE");
  EXPECT_FALSE(MacKey::load("").has_value());
  ::setenv("LANE_KEY_FILE", hex_path.c_str(), 1);
  EXPECT_TRUE(MacKey::load("").has_value());
  ::unsetenv("LANE_KEY_FILE");
}

TEST(Mac, KeyFilesOthersCanReadAreRefused) {
  const std::string key = MacKey::generate().hex();
  for (mode_t m : {0640, 0604, 0620, 0644, 0666}) {
    auto p = write_file("open.hex", key, m);
    try {
      MacKey::from_file(p);
      ADD_FAILURE() << "mode " << std::oct << m << " accepted";
    } catch (const MacKeyError& e) {
      EXPECT_NE(std::string(e.what()).find("chmod 600"), std::string::npos) << e.what();
    }
  }
  EXPECT_NO_THROW(MacKey::from_file(write_file("owner.hex", key, 0400)));
}

}  // namespace
}  // namespace lane
