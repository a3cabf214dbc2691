// MacKey: Poly1305 under a one-time key from XChaCha20(key, nonce) over byte ranges, key files
// (hex or raw, refused when others may read them), $LANE_KEY_FILE.
#include <gtest/gtest.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>

#include "core/bus/bus_security.h"
#include "core/bus/mac.h"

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
  const Nonce n = MacKey::fresh_nonce();
  std::vector<uint8_t> msg = {1, 2, 3, 4, 5};
  Mac mac = k.tag(n.data(), {{msg.data(), msg.size()}});
  EXPECT_TRUE(k.check(n.data(), {{msg.data(), msg.size()}}, mac.data()));
  msg[2] ^= 1;
  EXPECT_FALSE(k.check(n.data(), {{msg.data(), msg.size()}}, mac.data()));
  msg[2] ^= 1;
  Mac bad = mac;
  bad[kMacBytes - 1] ^= 1;
  EXPECT_FALSE(k.check(n.data(), {{msg.data(), msg.size()}}, bad.data()));
  Nonce other = n;
  other[kNonceBytes - 1] ^= 1;  // the nonce picks the one-time key
  EXPECT_FALSE(k.check(other.data(), {{msg.data(), msg.size()}}, mac.data()));
  EXPECT_FALSE(MacKey::generate().check(n.data(), {{msg.data(), msg.size()}}, mac.data()));
  EXPECT_NE(MacKey::fresh_nonce(), MacKey::fresh_nonce());
}

TEST(Mac, IsTheSecretboxConstructionAndPartsConcatenate) {
  // The tag of M is the Poly1305 tag that libsodium's crypto_secretbox_xchacha20poly1305 (same
  // key and nonce) puts on a ciphertext equal to M: its one-time key is the first 32 bytes of
  // the XChaCha20 keystream and it encrypts with the bytes after them, so encrypting
  // M xor keystream[32 ..] gives the ciphertext M.
  std::array<uint8_t, 32> kb{};
  for (int i = 0; i < 32; ++i) kb[i] = static_cast<uint8_t>(i);
  Nonce n{};
  for (size_t i = 0; i < kNonceBytes; ++i) n[i] = static_cast<uint8_t>(0x40 + i);
  MacKey k(kb);
  ASSERT_GE(sodium_init(), 0);
  for (size_t len : {0, 1, 4, 15, 16, 17, 31, 32, 33, 64, 1000}) {
    std::vector<uint8_t> msg(len);
    for (size_t i = 0; i < len; ++i) msg[i] = static_cast<uint8_t>(i * 7 + 3);
    std::vector<uint8_t> ks(32 + len), plain(len), cipher(len);
    crypto_stream_xchacha20(ks.data(), ks.size(), n.data(), kb.data());
    for (size_t i = 0; i < len; ++i) plain[i] = msg[i] ^ ks[32 + i];
    Mac box{};
    ASSERT_EQ(crypto_secretbox_xchacha20poly1305_detached(cipher.data(), box.data(), plain.data(), len, n.data(),
                                                          kb.data()),
              0);
    ASSERT_EQ(cipher, msg) << len;
    EXPECT_EQ(hex(k.tag(n.data(), {{msg.data(), msg.size()}})), hex(box)) << len;
  }
  EXPECT_EQ(hex(k.tag(n.data(), {{"la", 2}, {"", 0}, {"ne", 2}})), hex(k.tag(n.data(), {{"lane", 4}})));
}

TEST(Mac, KeyFiles) {
  MacKey k = MacKey::generate();
  auto hex_path = write_file("k.hex", k.hex() + "\n");
  MacKey from_hex = MacKey::from_file(hex_path);
  std::vector<uint8_t> msg = {9, 9};
  const Nonce n = MacKey::fresh_nonce();
  EXPECT_TRUE(from_hex.check(n.data(), {{msg.data(), msg.size()}}, k.tag(n.data(), {{msg.data(), msg.size()}}).data()));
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

TEST(Mac, KeyFileIsOpenedOnceAndMustBeTheUsersOwn) {
  const std::string key = MacKey::generate().hex();
  const std::string real = write_file("real.hex", key);
  // A symlink to a good key file is refused (O_NOFOLLOW), and so is a directory.
  const std::string link = ::testing::TempDir() + "link.hex";
  ::unlink(link.c_str());
  ASSERT_EQ(::symlink(real.c_str(), link.c_str()), 0);
  EXPECT_THROW(MacKey::from_file(link), MacKeyError);
  EXPECT_THROW(MacKey::from_file(::testing::TempDir()), MacKeyError);
  if (::geteuid() == 0) {  // another user's file, even mode 0600
    const std::string theirs = write_file("theirs.hex", key);
    ASSERT_EQ(::chown(theirs.c_str(), 65534, 65534), 0);
    try {
      MacKey::from_file(theirs);
      ADD_FAILURE() << "another user's key file accepted";
    } catch (const MacKeyError& e) {
      EXPECT_NE(std::string(e.what()).find("owned by uid 65534"), std::string::npos) << e.what();
    }
  }
  EXPECT_NO_THROW(MacKey::from_file(real));
}

TEST(Mac, RunKeyIsKeyedBlake2bOverContextAndRunId) {
  std::array<uint8_t, 32> kb{};
  for (int i = 0; i < 32; ++i) kb[i] = static_cast<uint8_t>(100 + i);
  const MacKey file_key(kb);
  const std::string id(32, 'c');
  // By hand: BLAKE2b-256 keyed with the file's key over "lane-lcm run key v1\0" + id.
  ASSERT_GE(sodium_init(), 0);
  std::string msg("lane-lcm run key v1");
  msg.push_back('\0');
  msg += id;
  std::array<uint8_t, 32> want{};
  crypto_generichash(want.data(), want.size(), reinterpret_cast<const uint8_t*>(msg.data()), msg.size(), kb.data(),
                     kb.size());
  EXPECT_EQ(file_key.for_run(id).hex(), MacKey(want).hex());
  EXPECT_NE(file_key.for_run(id).hex(), file_key.for_run(std::string(32, 'd')).hex());
  EXPECT_NE(file_key.for_run(id).hex(), file_key.hex());
}

TEST(BusSecurity, NoKeyWithAuthOnIsARefusal) {
  ::unsetenv("LANE_KEY_FILE");
  ::unsetenv("LANE_RUN_ID");
  BusSecurity s;
  try {
    bus_key(s, "lane-replay");
    ADD_FAILURE() << "no key accepted with security.auth on";
  } catch (const MacKeyError& e) {
    EXPECT_NE(std::string(e.what()).find("refusing to run unauthenticated"), std::string::npos) << e.what();
  }
  s.auth = false;
  EXPECT_FALSE(bus_key(s, "lane-replay").has_value());
  // With a key: the run's key when a run id is given (config first, else $LANE_RUN_ID).
  const MacKey k = MacKey::generate();
  s.auth = true;
  s.key_file = write_file("bus.hex", k.hex());
  EXPECT_EQ(bus_key(s, "x")->hex(), k.hex());
  ::setenv("LANE_RUN_ID", std::string(32, 'e').c_str(), 1);
  EXPECT_EQ(bus_key(s, "x")->hex(), k.for_run(std::string(32, 'e')).hex());
  s.run_id = std::string(32, 'f');
  EXPECT_EQ(bus_key(s, "x")->hex(), k.for_run(std::string(32, 'f')).hex());
  ::unsetenv("LANE_RUN_ID");
  s.run_id = "not-hex";
  EXPECT_THROW(bus_key(s, "x"), MacKeyError);
}

}  // namespace
}  // namespace lane
