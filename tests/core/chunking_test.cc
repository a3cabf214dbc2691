#include <gtest/gtest.h>

#include <cstdint>
#include <numeric>
#include <random>

#include "core/bus/chunking.h"

namespace lane {
namespace {

std::vector<uint8_t> payload(size_t n) {
  std::vector<uint8_t> p(n);
  std::mt19937 rng(1);
  for (auto& b : p) b = static_cast<uint8_t>(rng());
  return p;
}

TEST(Chunking, Ranges) {
  auto r = chunk_ranges(10, 4);
  ASSERT_EQ(r.size(), 3u);
  EXPECT_EQ(r[0], std::make_pair(size_t(0), size_t(4)));
  EXPECT_EQ(r[2], std::make_pair(size_t(8), size_t(10)));
  EXPECT_EQ(chunk_ranges(0, 4).size(), 1u);  // an empty payload is one empty chunk
  EXPECT_EQ(chunk_ranges(8, 4).size(), 2u);
}

TEST(Chunking, ReassemblesOutOfOrderWithLostChunksReRequested) {
  auto p = payload(1000);
  auto ranges = chunk_ranges(p.size(), 64);
  const int n = static_cast<int>(ranges.size());
  Reassembler r;
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), std::mt19937(3));
  std::vector<int> lost = {order[0], order[5], order[n - 1]};
  for (int i : order) {
    if (std::find(lost.begin(), lost.end(), i) != lost.end()) continue;
    auto [b, e] = ranges[i];
    EXPECT_EQ(r.add(9, i, n, p.size(), p.data() + b, e - b, 1.0), Reassembler::Result::kIncomplete);
  }
  EXPECT_FALSE(r.complete(9));
  auto missing = r.missing(9);
  std::sort(lost.begin(), lost.end());
  EXPECT_EQ(missing, lost);
  EXPECT_EQ(r.stale(1.5, 1.0).size(), 0u);
  EXPECT_EQ(r.stale(2.5, 1.0), std::vector<int64_t>{9});
  // Re-send what is missing, once duplicated.
  for (int i : missing) {
    auto [b, e] = ranges[i];
    r.add(9, i, n, p.size(), p.data() + b, e - b, 3.0);
    auto again = r.add(9, i, n, p.size(), p.data() + b, e - b, 3.0);
    EXPECT_NE(again, Reassembler::Result::kRejected);
  }
  ASSERT_TRUE(r.complete(9));
  EXPECT_EQ(r.take(9), p);
  EXPECT_EQ(r.open(), 0u);
}

TEST(Chunking, RejectsInconsistentChunks) {
  Reassembler r;
  uint8_t d[8] = {};
  EXPECT_EQ(r.add(1, 0, 2, 16, d, 8, 0), Reassembler::Result::kIncomplete);
  EXPECT_EQ(r.add(1, 1, 3, 16, d, 8, 0), Reassembler::Result::kRejected);   // count changed
  EXPECT_EQ(r.add(1, 1, 2, 20, d, 8, 0), Reassembler::Result::kRejected);   // total changed
  EXPECT_EQ(r.add(1, 2, 2, 16, d, 8, 0), Reassembler::Result::kRejected);   // index out of range
  EXPECT_EQ(r.add(1, -1, 2, 16, d, 8, 0), Reassembler::Result::kRejected);
  EXPECT_EQ(r.add(2, 0, 1, 4, d, 8, 0), Reassembler::Result::kRejected);    // chunk larger than total
  Reassembler small(100);
  EXPECT_EQ(small.add(3, 0, 2, 1000, d, 8, 0), Reassembler::Result::kRejected);  // over the size cap
  // A hostile chunk count is refused before a chunk table is made: over max_chunks (default
  // 65536), or more chunks than the total has bytes.
  EXPECT_EQ(r.add(5, 0, INT32_MAX, 1 << 29, d, 8, 0), Reassembler::Result::kRejected);
  EXPECT_EQ(r.add(6, 0, 65537, 1 << 20, d, 8, 0), Reassembler::Result::kRejected);
  EXPECT_EQ(r.add(7, 0, 9, 8, d, 1, 0), Reassembler::Result::kRejected);
  EXPECT_EQ(r.add(8, 0, 8, 8, d, 1, 0), Reassembler::Result::kIncomplete);  // 8 chunks of 1 byte: fine
  Reassembler few(1 << 20, 64, 4);
  EXPECT_EQ(few.add(9, 0, 5, 100, d, 8, 0), Reassembler::Result::kRejected);
  EXPECT_EQ(few.add(9, 0, 4, 100, d, 8, 0), Reassembler::Result::kIncomplete);
  // Sizes that do not add up to the total are rejected when the last chunk arrives.
  Reassembler s;
  EXPECT_EQ(s.add(4, 0, 2, 12, d, 4, 0), Reassembler::Result::kIncomplete);
  EXPECT_EQ(s.add(4, 1, 2, 12, d, 4, 0), Reassembler::Result::kRejected);
  EXPECT_FALSE(s.complete(4));
}

TEST(Chunking, BoundsOpenPayloads) {
  Reassembler r(1 << 20, 2);
  uint8_t d[4] = {};
  r.add(1, 0, 2, 8, d, 4, 0);
  r.add(2, 0, 2, 8, d, 4, 0);
  r.add(3, 0, 2, 8, d, 4, 0);
  EXPECT_EQ(r.open(), 2u);
  EXPECT_TRUE(r.missing(1).empty());  // the oldest was dropped
  EXPECT_EQ(r.missing(3), std::vector<int>{1});
}

TEST(Chunking, SentPayloadsKeepsTheNewest) {
  SentPayloads s(2);
  s.put(1, {1});
  s.put(2, {2});
  s.put(3, {3});
  EXPECT_EQ(s.get(1), nullptr);
  ASSERT_NE(s.get(3), nullptr);
  EXPECT_EQ((*s.get(3))[0], 3);
}

}  // namespace
}  // namespace lane
