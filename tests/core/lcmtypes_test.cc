// Encode/decode round trip of every lane type; malformed bytes are refused, not crashed on.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <new>
#include <random>

#include "tests/core/lcm_samples.h"

// Bytes allocated through operator new in this test binary (issue 48: no decoder may allocate
// more than a small multiple of the message it decodes).
static size_t g_allocated = 0;
void* operator new(size_t n) {
  g_allocated += n;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, size_t) noexcept { std::free(p); }

namespace lane {
namespace {

template <class T>
void expect_round_trip(const std::vector<uint8_t>& bytes) {
  T m;
  ASSERT_EQ(m.decode(bytes.data(), 0, static_cast<int>(bytes.size())), static_cast<int>(bytes.size()));
  EXPECT_EQ(testing::encode(m), bytes);
  // Truncated and corrupted-fingerprint bytes are rejected.
  T t;
  EXPECT_LT(t.decode(bytes.data(), 0, static_cast<int>(bytes.size()) - 1), 0);
  std::vector<uint8_t> bad = bytes;
  bad[0] ^= 0xff;
  EXPECT_LT(t.decode(bad.data(), 0, static_cast<int>(bad.size())), 0);
}

TEST(LcmTypes, EveryTypeRoundTrips) {
  auto s = testing::all_samples();
  expect_round_trip<transition_t>(s.at("transition_t"));
  expect_round_trip<ack_t>(s.at("ack_t"));
  expect_round_trip<batch_request_t>(s.at("batch_request_t"));
  expect_round_trip<batch_chunk_t>(s.at("batch_chunk_t"));
  expect_round_trip<policy_chunk_t>(s.at("policy_chunk_t"));
  expect_round_trip<bonus_t>(s.at("bonus_t"));
  expect_round_trip<embedder_status_t>(s.at("embedder_status_t"));
  expect_round_trip<episode_t>(s.at("episode_t"));
  expect_round_trip<stats_t>(s.at("stats_t"));
  expect_round_trip<heartbeat_t>(s.at("heartbeat_t"));
  expect_round_trip<control_t>(s.at("control_t"));
  expect_round_trip<priority_update_t>(s.at("priority_update_t"));
  expect_round_trip<header_t>(s.at("header_t"));
}

// Hostile bytes with an intact fingerprint (issue 24): at every offset of a real message, a
// length-sized field overwritten with hostile values (-1, 0, 2^31-1, 2^30, INT32_MIN; int16 and
// int8 lengths too), every truncation, and random garbage after the fingerprint. The decoders are
// bounded (lcmtypes/harden_decoders.cmake): decode returns < 0 or the bytes it read, and never
// throws (lcm-gen's own decoders threw std::length_error / std::bad_alloc on these).
template <class T>
void expect_hostile_bytes_refused(const std::vector<uint8_t>& bytes) {
  const int n = static_cast<int>(bytes.size());
  auto decode = [](std::vector<uint8_t>& b, int len) {
    T m;
    int rc = -1;
    const size_t before = g_allocated;
    EXPECT_NO_THROW(rc = m.decode(b.data(), 0, len));
    EXPECT_LE(rc, len);  // never reads past what it was given
    // At most 8x the bytes decoded (a string element: 5 on the wire, 32 in memory), plus a page.
    EXPECT_LE(g_allocated - before, 8 * size_t(std::max(len, 0)) + 4096) << "at length " << len;
  };
  const uint32_t v32[] = {0xffffffffu, 0u, 0x7fffffffu, 0x40000000u, 0x80000000u};
  for (int i = 8; i < n; ++i) {
    for (uint32_t v : v32) {
      std::vector<uint8_t> b = bytes;
      for (int k = 0; k < 4 && i + k < n; ++k) b[i + k] = uint8_t(v >> (24 - 8 * k));
      decode(b, n);
    }
    for (uint16_t v : {uint16_t(0xffff), uint16_t(0x8000), uint16_t(0x7fff)}) {
      std::vector<uint8_t> b = bytes;
      b[i] = uint8_t(v >> 8);
      if (i + 1 < n) b[i + 1] = uint8_t(v);
      decode(b, n);
    }
    for (uint8_t v : {uint8_t(0xff), uint8_t(0x80), uint8_t(0x7f)}) {
      std::vector<uint8_t> b = bytes;
      b[i] = v;
      decode(b, n);
    }
  }
  for (int len = 0; len < n; ++len) {
    std::vector<uint8_t> b = bytes;
    decode(b, len);
  }
  std::mt19937 rng(7);
  for (int trial = 0; trial < 300; ++trial) {
    std::vector<uint8_t> b = bytes;
    const int from = 8 + int(rng() % uint32_t(std::max(1, n - 8)));
    for (int k = from; k < n; ++k) b[k] = uint8_t(rng());
    decode(b, n);
  }
}

TEST(LcmTypes, HostileBytesNeverThrow) {
  auto s = testing::all_samples();
  expect_hostile_bytes_refused<transition_t>(s.at("transition_t"));
  expect_hostile_bytes_refused<ack_t>(s.at("ack_t"));
  expect_hostile_bytes_refused<batch_request_t>(s.at("batch_request_t"));
  expect_hostile_bytes_refused<batch_chunk_t>(s.at("batch_chunk_t"));
  expect_hostile_bytes_refused<policy_chunk_t>(s.at("policy_chunk_t"));
  expect_hostile_bytes_refused<bonus_t>(s.at("bonus_t"));
  expect_hostile_bytes_refused<embedder_status_t>(s.at("embedder_status_t"));
  expect_hostile_bytes_refused<episode_t>(s.at("episode_t"));
  expect_hostile_bytes_refused<stats_t>(s.at("stats_t"));
  expect_hostile_bytes_refused<heartbeat_t>(s.at("heartbeat_t"));
  expect_hostile_bytes_refused<control_t>(s.at("control_t"));
  expect_hostile_bytes_refused<priority_update_t>(s.at("priority_update_t"));
  expect_hostile_bytes_refused<header_t>(s.at("header_t"));
}

// The packet: a real transition with image_bytes = -1 (everything else valid).
TEST(LcmTypes, NegativeImageBytesIsRefused) {
  transition_t t = testing::sample_transition();
  std::vector<uint8_t> b = testing::encode(t);
  const int32_t n = t.image_bytes;
  // image_bytes sits right before the image data, big-endian.
  size_t at = b.size();
  for (size_t i = 8; i + 4 <= b.size(); ++i)
    if (b[i] == uint8_t(n >> 24) && b[i + 1] == uint8_t(n >> 16) && b[i + 2] == uint8_t(n >> 8) &&
        b[i + 3] == uint8_t(n) && i + 4 + size_t(n) < b.size() &&
        std::equal(t.images.begin(), t.images.end(), b.begin() + long(i) + 4)) {
      at = i;
      break;
    }
  ASSERT_LT(at, b.size());
  for (int k = 0; k < 4; ++k) b[at + k] = 0xff;
  transition_t m;
  int rc = 0;
  EXPECT_NO_THROW(rc = m.decode(b.data(), 0, static_cast<int>(b.size())));
  EXPECT_LT(rc, 0);
}

TEST(LcmTypes, EveryLcmFileHasASample) {
  auto s = testing::all_samples();
  int n = 0;
  for (auto& e : std::filesystem::directory_iterator("lcmtypes")) {
    if (e.path().extension() != ".lcm") continue;
    ++n;
    EXPECT_TRUE(s.count(e.path().stem().string())) << "no sample for " << e.path();
  }
  EXPECT_EQ(n, static_cast<int>(s.size()));
}

TEST(LcmTypes, TransitionFieldsSurvive) {
  transition_t t;
  auto b = testing::all_samples().at("transition_t");
  ASSERT_GT(t.decode(b.data(), 0, static_cast<int>(b.size())), 0);
  EXPECT_EQ(t.actor_id, 3);
  EXPECT_EQ(t.record_seq, 42);
  EXPECT_TRUE(t.is_demo);
  EXPECT_TRUE(t.truncated);
  EXPECT_FLOAT_EQ(t.action[5], 0.5f);
  EXPECT_EQ(t.images.size(), 96u);
  EXPECT_EQ(t.images[95], static_cast<uint8_t>(95 * 5));
  EXPECT_EQ(t.task, "lift");
}

}  // namespace
}  // namespace lane
