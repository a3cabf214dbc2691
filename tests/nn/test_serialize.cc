#include <gtest/gtest.h>

#include <cstdio>

#include "tests/nn/gradcheck.h"

namespace lane::nn {
namespace {

TEST(Serialize, RoundTripsBytesAndFile) {
  std::mt19937 rng(1);
  auto a = make_mlp<float>("actor", 4, {8}, 6);
  auto b = make_mlp<float>("actor", 4, {8}, 6);
  a.init(rng);
  const auto bytes = serialize_params(a.params());
  // header 12 + per tensor (2 + name + 8) + 4 * scalars
  size_t want = 12 + 4 * size_t(count_scalars(a.params()));
  for (auto* p : a.params()) want += 2 + p->name.size() + 8;
  EXPECT_EQ(bytes.size(), want);
  EXPECT_EQ(std::string(bytes.begin(), bytes.begin() + 4), "LNNW");
  deserialize_params(bytes, b.params());
  for (size_t i = 0; i < a.params().size(); ++i) EXPECT_TRUE(a.params()[i]->value == b.params()[i]->value);

  const std::string path = ::testing::TempDir() + "/lane_nn_weights.bin";
  auto c = make_mlp<float>("actor", 4, {8}, 6);
  save_params(path, a.params());
  load_params(path, c.params());
  EXPECT_TRUE(c.params()[2]->value == a.params()[2]->value);
  std::remove(path.c_str());
}

TEST(Serialize, BytesAreTheDocumentedLayout) {
  Param<float> a("a", 1, 2);
  a.value << 1.0f, -2.0f;
  const auto bytes = serialize_params<float>({&a});
  const std::vector<uint8_t> want{'L', 'N', 'N', 'W', 1, 0, 0, 0, 1, 0, 0, 0,  // magic, version, count
                                  1, 0, 'a', 1, 0, 0, 0, 2, 0, 0, 0,             // name, rows, cols
                                  0, 0, 0x80, 0x3f, 0, 0, 0, 0xc0};              // 1.0f, -2.0f
  EXPECT_EQ(bytes, want);
}

TEST(Serialize, RejectsWrongShapeWithClearMessageAndKeepsOldValues) {
  std::mt19937 rng(2);
  auto a = make_mlp<float>("actor", 4, {8}, 6);
  auto wrong = make_mlp<float>("actor", 4, {9}, 6);
  a.init(rng);
  wrong.init(rng);
  const Matf before = wrong.params()[0]->value;
  const auto bytes = serialize_params(a.params());
  try {
    deserialize_params(bytes, wrong.params());
    FAIL() << "no throw";
  } catch (const FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("'actor.0.fc.weight' has shape 8x4 in data, 9x4 expected"), std::string::npos)
        << e.what();
  }
  EXPECT_TRUE(wrong.params()[0]->value == before);  // untouched
}

TEST(Serialize, RejectsCorruptBlobs) {
  auto a = make_mlp<float>("q", 2, {3}, 1);
  auto bytes = serialize_params(a.params());
  auto truncated = bytes;
  truncated.pop_back();
  EXPECT_THROW(deserialize_params(truncated, a.params()), FormatError);
  auto longer = bytes;
  longer.push_back(0);
  EXPECT_THROW(deserialize_params(longer, a.params()), FormatError);
  auto bad_magic = bytes;
  bad_magic[0] = 'X';
  EXPECT_THROW(deserialize_params(bad_magic, a.params()), FormatError);
  auto bad_version = bytes;
  bad_version[4] = 2;
  EXPECT_THROW(deserialize_params(bad_version, a.params()), FormatError);
  auto other = make_mlp<float>("p", 2, {3}, 1);  // same shapes, other names
  EXPECT_THROW(deserialize_params(bytes, other.params()), FormatError);
  auto fewer = make_mlp<float>("q", 2, {}, 1);
  EXPECT_THROW(deserialize_params(bytes, fewer.params()), FormatError);
}

TEST(Serialize, DoubleSetsLoadFloatBlobs) {
  auto f = make_mlp<float>("m", 2, {3}, 1);
  auto d = make_mlp<double>("m", 2, {3}, 1);
  std::mt19937 rng(3);
  f.init(rng);
  deserialize_params(serialize_params(f.params()), d.params());
  EXPECT_TRUE(d.params()[0]->value.cast<float>() == f.params()[0]->value);
}

}  // namespace
}  // namespace lane::nn
