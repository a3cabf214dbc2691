#include <gtest/gtest.h>

#include <vector>

#include "core/nn/augment.h"

namespace lane::nn {
namespace {

TEST(Shift, ByHandWithReplicatedBorder) {
  // one 3x3 single-channel image 1..9, pad 1, shift (sy, sx) = (0, 2): out(y,x) = in(clamp(y-1), clamp(x+1))
  const std::vector<uint8_t> in{1, 2, 3, 4, 5, 6, 7, 8, 9};
  std::vector<uint8_t> out(9);
  const int shifts[2] = {0, 2};
  shift_images(in.data(), out.data(), 1, 3, 3, 1, 1, shifts);
  const std::vector<uint8_t> want{2, 3, 3, 2, 3, 3, 5, 6, 6};
  EXPECT_EQ(out, want);
}

TEST(Shift, CenterShiftIsIdentityAndChannelsMoveTogether) {
  std::vector<uint8_t> in(2 * 4 * 5 * 3);
  for (size_t i = 0; i < in.size(); ++i) in[i] = uint8_t(i);
  std::vector<uint8_t> out(in.size());
  const int center[4] = {2, 2, 2, 2};
  shift_images(in.data(), out.data(), 2, 4, 5, 3, 2, center);
  EXPECT_EQ(out, in);
  const int right[4] = {2, 3, 2, 2};  // sample 0 moves one pixel: out(y,x) = in(y, x+1)
  shift_images(in.data(), out.data(), 2, 4, 5, 3, 2, right);
  for (int c = 0; c < 3; ++c) EXPECT_EQ(out[c], in[3 + c]);
  EXPECT_EQ(out[4 * 3 + 0], in[4 * 3 + 0]);  // last column replicated
}

TEST(Shift, RandomShiftStaysInRangeAndIsSeeded) {
  // each row of the image holds its row index * 10 + column, so a shift is readable off pixel (1,1)
  const int H = 8, W = 8, pad = 2, B = 32;
  std::vector<uint8_t> in(size_t(B) * H * W);
  for (int b = 0; b < B; ++b)
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) in[(size_t(b) * H + y) * W + x] = uint8_t(y * 10 + x);
  std::vector<uint8_t> o1(in.size()), o2(in.size());
  std::mt19937 r1(5), r2(5);
  random_shift(in.data(), o1.data(), B, H, W, 1, pad, r1);
  random_shift(in.data(), o2.data(), B, H, W, 1, pad, r2);
  EXPECT_EQ(o1, o2);
  bool moved = false;
  for (int b = 0; b < B; ++b) {
    const int v = o1[(size_t(b) * H + 3) * W + 3];  // pixel (3,3) comes from (3 + dy, 3 + dx), |d| <= pad
    const int dy = v / 10 - 3, dx = v % 10 - 3;
    EXPECT_LE(std::abs(dy), pad);
    EXPECT_LE(std::abs(dx), pad);
    moved |= dy != 0 || dx != 0;
  }
  EXPECT_TRUE(moved);
}

TEST(ImagesToBatch, ScalesAndOffsets) {
  const std::vector<uint8_t> in{0, 255, 51, 102};
  Mat<float> m;
  images_to_batch(in.data(), 2, 2, 1.f / 255.f, -0.5f, m);
  EXPECT_FLOAT_EQ(m(0, 0), -0.5f);
  EXPECT_FLOAT_EQ(m(1, 0), 0.5f);
  EXPECT_NEAR(m(0, 1), -0.3f, 1e-6);
}

}  // namespace
}  // namespace lane::nn
