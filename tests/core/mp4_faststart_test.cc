// mp4_faststart on MP4 box trees built by hand: moov moved before mdat, every stco / co64 chunk
// offset shifted by moov's size (numbers worked out below), files already fast left alone,
// malformed boxes refused.
#include "core/interop/mp4_faststart.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

namespace lane {
namespace {

using Bytes = std::vector<uint8_t>;

void put(Bytes* b, uint64_t v, int n) {
  for (int i = n - 1; i >= 0; --i) b->push_back(static_cast<uint8_t>((v >> (8 * i)) & 0xff));
}
Bytes box(const std::string& type, const Bytes& body) {
  Bytes b;
  put(&b, 8 + body.size(), 4);
  b.insert(b.end(), type.begin(), type.end());
  b.insert(b.end(), body.begin(), body.end());
  return b;
}
Bytes cat(std::initializer_list<Bytes> parts) {
  Bytes out;
  for (const Bytes& p : parts) out.insert(out.end(), p.begin(), p.end());
  return out;
}
// A chunk table: version/flags, count, entries of `width` bytes.
Bytes table(const std::string& type, const std::vector<uint64_t>& offsets) {
  Bytes body;
  put(&body, 0, 4);
  put(&body, offsets.size(), 4);
  for (uint64_t o : offsets) put(&body, o, type == "co64" ? 8 : 4);
  return box(type, body);
}
Bytes moov_with(const Bytes& tbl) {
  return box("moov", box("trak", box("mdia", box("minf", box("stbl", tbl)))));
}
uint64_t get(const Bytes& b, size_t at, int n) {
  uint64_t v = 0;
  for (int i = 0; i < n; ++i) v = (v << 8) | b[at + i];
  return v;
}

// ftyp (16 bytes) at 0, mdat (8 + 12) at 16: samples at 24 and 30. moov = 8 + 8 + 8 + 8 + 8 +
// stco (8 + 8 + 2 x 4 = 24) = 64 bytes, moved to 16: the samples move by 64 to 88 and 94.
TEST(Mp4Faststart, MovesMoovBeforeMdatAndShiftsChunkOffsets) {
  const Bytes ftyp = box("ftyp", Bytes(8, 'x'));
  const Bytes mdat = box("mdat", Bytes(12, 's'));
  const Bytes moov = moov_with(table("stco", {24, 30}));
  ASSERT_EQ(moov.size(), 64u);
  const Bytes out = mp4_faststart(cat({ftyp, mdat, moov}));
  ASSERT_EQ(out.size(), 16u + 20 + 64);
  EXPECT_EQ(std::string(out.begin() + 4, out.begin() + 8), "ftyp");
  EXPECT_EQ(std::string(out.begin() + 20, out.begin() + 24), "moov");
  EXPECT_EQ(std::string(out.begin() + 84, out.begin() + 88), "mdat");
  // The stco entries: moov at 16, its table's entries 16 + 40 + 16 = 72 and 76.
  EXPECT_EQ(get(out, 72, 4), 88u);
  EXPECT_EQ(get(out, 76, 4), 94u);
  EXPECT_EQ(out[88], 's');
  // Already fast: unchanged.
  EXPECT_EQ(mp4_faststart(out), out);
}

TEST(Mp4Faststart, Co64OffsetsToo) {
  const Bytes ftyp = box("ftyp", Bytes(8, 'x'));
  const Bytes mdat = box("mdat", Bytes(4, 's'));
  const Bytes moov = moov_with(table("co64", {24}));  // 8 x 5 + 8 + 8 + 8 = 64 bytes
  const Bytes out = mp4_faststart(cat({ftyp, mdat, moov}));
  EXPECT_EQ(get(out, 16 + 56, 8), 24u + moov.size());
}

TEST(Mp4Faststart, RefusesMalformedFiles) {
  const Bytes ftyp = box("ftyp", Bytes(8, 'x'));
  const Bytes mdat = box("mdat", Bytes(12, 's'));
  Bytes moov = moov_with(table("stco", {24, 30}));
  EXPECT_THROW(mp4_faststart(cat({ftyp, mdat})), std::runtime_error);  // no moov
  Bytes past = cat({ftyp, mdat, moov});
  past[16 + 3] = 200;  // mdat claims more bytes than the file has
  EXPECT_THROW(mp4_faststart(past), std::runtime_error);
  Bytes count = cat({ftyp, mdat, moov});
  count[36 + 40 + 15] = 9;  // stco claims 9 entries in room for 2
  EXPECT_THROW(mp4_faststart(count), std::runtime_error);
  EXPECT_THROW(mp4_faststart(cat({ftyp, mdat, moov_with(table("stco", {500}))})), std::runtime_error);
  EXPECT_THROW(mp4_faststart(Bytes{0, 0, 0}), std::runtime_error);  // a header cut short
}

}  // namespace
}  // namespace lane
