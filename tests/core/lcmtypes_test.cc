// Encode/decode round trip of every lane type; malformed bytes are refused, not crashed on.
#include <gtest/gtest.h>

#include <filesystem>

#include "tests/core/lcm_samples.h"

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
