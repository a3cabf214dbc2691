// The TD-MPC model's bytes (core/policy/tdmpc_model.h: encode_tdmpc_model / decode_tdmpc_model) and the
// actor's TdmpcPolicy (core/policy/tdmpc_policy.h): a round trip keeps every parameter bit for bit and
// plans the same actions as the original model; truncated, corrupted and randomly flipped bytes
// throw nn::FormatError and nothing else.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/nn/augment.h"
#include "core/nn/serialize.h"
#include "core/policy/tdmpc_policy.h"

namespace lane {
namespace {

using nn::Matf;

TdmpcSpec pixel_spec() {
  TdmpcSpec t;
  t.obs.n_cameras = 2;
  t.obs.height = t.obs.width = 16;
  t.obs.proprio_dim = 5;
  t.obs.action_dim = 3;
  t.obs.filters = 4;
  t.obs.strides = {2, 2};
  t.latent_dim = 8;
  t.enc_dim = 16;
  t.mlp_dim = 16;
  return t;
}

TdmpcSpec state_spec() {
  TdmpcSpec t;
  t.obs.n_cameras = 0;
  t.obs.proprio_dim = 6;
  t.obs.action_dim = 2;
  t.obs.strides = {};
  t.latent_dim = 8;
  t.enc_dim = 16;
  t.mlp_dim = 16;
  return t;
}

// TD-MPC's init zeroes the last layers of R and Q (every plan would score 0): perturb every
// parameter so rewards, values and the elites all depend on the weights.
TdmpcModel<float> random_model(const TdmpcSpec& s, uint32_t seed) {
  TdmpcModel<float> m(s);
  std::mt19937 rng(seed);
  m.init(rng);
  std::normal_distribution<float> n(0.f, 0.2f);
  for (auto* p : m.params())
    for (Eigen::Index i = 0; i < p->value.size(); ++i) p->value.data()[i] += n(rng);
  return m;
}

struct Obs {
  std::vector<uint8_t> images;
  std::vector<float> proprio;
};

Obs random_obs(const TdmpcSpec& s, std::mt19937& rng) {
  Obs o;
  o.images.resize(size_t(s.obs.pixels() ? s.obs.image_bytes() : 0));
  for (auto& b : o.images) b = uint8_t(rng() & 0xff);
  std::normal_distribution<float> n(0.f, 1.f);
  o.proprio.resize(size_t(s.obs.proprio_dim));
  for (auto& x : o.proprio) x = n(rng);
  return o;
}

// z = h(s) straight from the model, as the reference for TdmpcPolicy's encoding.
Matf encode_direct(const TdmpcModel<float>& m, const Obs& o) {
  const PolicySpec& s = m.spec().obs;
  Matf pixels, proprio = Eigen::Map<const Matf>(o.proprio.data(), s.proprio_dim, 1);
  if (s.pixels()) {
    std::vector<uint8_t> stacked(size_t(s.image_bytes()));
    stack_cameras(o.images.data(), s.n_cameras, s.height, s.width, stacked.data());
    nn::images_to_batch(stacked.data(), 1, s.image_bytes(), s.pixel_scale, s.pixel_offset, pixels);
  }
  TdmpcModel<float>::EncodeWs ws;
  return m.encode(pixels, proprio, ws);
}

MppiOptions small_planner() {
  MppiOptions o;
  o.horizon = 3;
  o.samples = 32;
  o.elites = 8;
  o.iterations = 3;
  o.policy_fraction = 0.25f;
  return o;
}

void put_i32(std::vector<uint8_t>& b, size_t at, int32_t v) { std::memcpy(b.data() + at, &v, 4); }
void put_f32(std::vector<uint8_t>& b, size_t at, float v) { std::memcpy(b.data() + at, &v, 4); }

// Byte offsets of the LNTM header (core/policy/tdmpc_model.h).
constexpr size_t kNCameras = 8, kHeight = 12, kWidth = 16, kProprio = 20, kAction = 24, kFilters = 28,
                 kNStrides = 44, kStrides = 48;
size_t floats_at(const TdmpcSpec& s) { return kStrides + 4 * s.obs.strides.size(); }
size_t latent_at(const TdmpcSpec& s) { return floats_at(s) + 16; }
size_t blob_size_at(const TdmpcSpec& s) { return latent_at(s) + 12; }

void expect_format_error(const std::vector<uint8_t>& b, const char* what) {
  EXPECT_THROW(decode_tdmpc_model(b), nn::FormatError) << what;
}

class TdmpcTransfer : public ::testing::TestWithParam<bool> {
 protected:
  TdmpcSpec spec() const { return GetParam() ? pixel_spec() : state_spec(); }
};

TEST_P(TdmpcTransfer, RoundTripKeepsEveryParameterBitForBit) {
  const TdmpcSpec s = spec();
  TdmpcModel<float> m = random_model(s, 3);
  const std::vector<uint8_t> bytes = encode_tdmpc_model(s, m);
  EXPECT_EQ(int64_t(m.params().size()) > 0, true);
  int64_t count = 0;
  for (auto* p : m.params()) count += p->value.size();
  EXPECT_EQ(tdmpc_param_count(s), count);

  TdmpcModel<float> back = decode_tdmpc_model(bytes);
  EXPECT_TRUE(back.spec() == s);
  const auto a = m.params(), b = back.params();
  ASSERT_EQ(a.size(), b.size());
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k]->name, b[k]->name);
    ASSERT_EQ(a[k]->value.size(), b[k]->value.size());
    EXPECT_EQ(std::memcmp(a[k]->value.data(), b[k]->value.data(), sizeof(float) * size_t(a[k]->value.size())), 0)
        << a[k]->name;
  }
  EXPECT_EQ(encode_tdmpc_model(s, back), bytes);  // and the bytes of the copy are the same bytes
}

TEST_P(TdmpcTransfer, PolicyPlansTheSameActionsAsTheOriginalModel) {
  const TdmpcSpec s = spec();
  TdmpcModel<float> m = random_model(s, 5);
  TdmpcPolicy policy = TdmpcPolicy::from_bytes(encode_tdmpc_model(s, m), small_planner());
  TdmpcPlanningModel direct_model(m);
  MppiPlanner direct(s.action_dim(), small_planner());

  std::mt19937 obs_rng(11), rng_policy(21), rng_direct(21);
  std::vector<float> a_policy(size_t(s.action_dim())), a_direct(a_policy.size());
  PlanOptions o;
  o.horizon = 3;
  bool any_nonzero = false;
  for (int t = 0; t < 6; ++t) {
    const Obs obs = random_obs(s, obs_rng);
    o.explore = t % 2 == 0;
    o.horizon = t < 3 ? 3 : 2;  // a shorter plan warm-started from a longer one
    policy.act(obs.images.data(), obs.proprio.data(), o, t == 0, rng_policy, a_policy.data());
    const Matf z = encode_direct(m, obs);
    ASSERT_EQ(policy.latent().rows(), s.latent_dim);
    EXPECT_TRUE(policy.latent() == z) << "step " << t;
    direct.plan(direct_model, z, o.horizon, o.min_std, o.explore, t == 0, rng_direct, a_direct.data());
    EXPECT_EQ(a_policy, a_direct) << "step " << t;
    EXPECT_TRUE(policy.planner().mean() == direct.mean()) << "step " << t;
    for (float x : a_policy) {
      EXPECT_TRUE(x >= -1.f && x <= 1.f);
      any_nonzero |= x != 0.f;
    }
  }
  EXPECT_TRUE(any_nonzero);
  EXPECT_EQ(rng_policy(), rng_direct());  // both consumed the same draws
}

TEST_P(TdmpcTransfer, PolicyActionIsPiOfTheLatent) {
  const TdmpcSpec s = spec();
  TdmpcModel<float> m = random_model(s, 7);
  TdmpcPolicy policy = TdmpcPolicy::from_bytes(encode_tdmpc_model(s, m), small_planner());
  std::mt19937 obs_rng(3), rng(1);
  const Obs obs = random_obs(s, obs_rng);
  std::vector<float> a(size_t(s.action_dim()));

  // Noise 0: exactly tanh(pi(z)) of the original model, and the rng is not touched.
  const std::mt19937 before = rng;
  policy.act_policy(obs.images.data(), obs.proprio.data(), 0.f, rng, a.data());
  EXPECT_TRUE(rng == before);
  nn::Sequential<float>::Workspace ws;
  const Matf expect = m.pi().forward(encode_direct(m, obs), ws).array().tanh().matrix();
  for (int i = 0; i < s.action_dim(); ++i) EXPECT_EQ(a[size_t(i)], expect(i, 0));

  // Noise 0.1: TD-MPC's pi(z, std) with the same draws as the planning adapter on the original.
  std::mt19937 r1(9), r2(9);
  policy.act_policy(obs.images.data(), obs.proprio.data(), 0.1f, r1, a.data());
  TdmpcPlanningModel pm(m);
  Matf noisy;
  pm.policy(encode_direct(m, obs), 0.1f, r2, noisy);
  bool moved = false;
  for (int i = 0; i < s.action_dim(); ++i) {
    EXPECT_EQ(a[size_t(i)], noisy(i, 0));
    EXPECT_LE(std::abs(a[size_t(i)] - expect(i, 0)), 0.3f + 1e-6f);  // the noise is clipped at 0.3
    moved |= a[size_t(i)] != expect(i, 0);
  }
  EXPECT_TRUE(moved);
}

TEST_P(TdmpcTransfer, TruncatedBytesThrowFormatError) {
  const TdmpcSpec s = spec();
  TdmpcModel<float> m = random_model(s, 1);
  const std::vector<uint8_t> bytes = encode_tdmpc_model(s, m);
  // Every length of the header and the blob's first tensors, then every 7th byte.
  for (size_t len = 0; len < bytes.size(); len += len < 400 ? 1 : 7) {
    const std::vector<uint8_t> cut(bytes.begin(), bytes.begin() + std::ptrdiff_t(len));
    EXPECT_THROW(decode_tdmpc_model(cut), nn::FormatError) << "length " << len;
  }
  std::vector<uint8_t> longer = bytes;
  longer.push_back(0);
  expect_format_error(longer, "a trailing byte");
  EXPECT_THROW(TdmpcPolicy::from_bytes(bytes.data(), bytes.size() - 1), nn::FormatError);
}

TEST_P(TdmpcTransfer, CorruptedFieldsThrowFormatError) {
  const TdmpcSpec s = spec();
  TdmpcModel<float> m = random_model(s, 2);
  const std::vector<uint8_t> good = encode_tdmpc_model(s, m);
  ASSERT_NO_THROW(decode_tdmpc_model(good));
  auto with_i32 = [&](size_t at, int32_t v) {
    std::vector<uint8_t> b = good;
    put_i32(b, at, v);
    return b;
  };
  expect_format_error(with_i32(0, 0x4c504e4c), "LNPL magic");
  expect_format_error(with_i32(4, 2), "version 2");
  expect_format_error(with_i32(4, 0), "version 0");
  expect_format_error(with_i32(kNCameras, -1), "negative cameras");
  expect_format_error(with_i32(kNCameras, 9), "9 cameras");
  expect_format_error(with_i32(kProprio, -1), "negative proprio");
  expect_format_error(with_i32(kProprio, 1 << 30), "huge proprio");
  expect_format_error(with_i32(kAction, 0), "zero actions");
  expect_format_error(with_i32(kAction, 1 << 20), "huge actions");
  expect_format_error(with_i32(kNStrides, -1), "negative stride count");
  expect_format_error(with_i32(kNStrides, 1 << 30), "huge stride count");
  expect_format_error(with_i32(latent_at(s), 0), "zero latent");
  expect_format_error(with_i32(latent_at(s), 1 << 30), "huge latent");
  expect_format_error(with_i32(latent_at(s) + 4, 0), "zero enc_dim");
  expect_format_error(with_i32(latent_at(s) + 8, 1 << 30), "huge mlp_dim");
  // In range but not the model the parameters are of: the tensor shapes disagree.
  expect_format_error(with_i32(latent_at(s) + 8, s.mlp_dim + 1), "another mlp_dim");
  expect_format_error(with_i32(kAction, s.action_dim() + 1), "another action_dim");
  // In range, but far more parameters than bytes: refused before the model is built (this one
  // would allocate 2 x 16384^2 floats of Q weights alone).
  try {
    decode_tdmpc_model(with_i32(latent_at(s) + 8, 16384));
    ADD_FAILURE() << "mlp_dim 16384 without its weights loaded";
  } catch (const nn::FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("the spec needs"), std::string::npos) << e.what();
  }
  {
    std::vector<uint8_t> b = good;
    put_f32(b, floats_at(s) + 8, std::nanf(""));
    expect_format_error(b, "NaN pixel scale");
  }
  {
    std::vector<uint8_t> b = good;
    const uint64_t n = 1ull << 40;
    std::memcpy(b.data() + blob_size_at(s), &n, 8);
    expect_format_error(b, "blob size field");
  }
  if (s.pixels()) {
    expect_format_error(with_i32(kHeight, 0), "zero height");
    expect_format_error(with_i32(kWidth, 2), "width 2");
    expect_format_error(with_i32(kHeight, 1 << 20), "huge height");
    expect_format_error(with_i32(kFilters, 0), "zero filters");
    expect_format_error(with_i32(kFilters, 1 << 20), "huge filters");
    expect_format_error(with_i32(kStrides, 0), "stride 0");
    expect_format_error(with_i32(kStrides, 99), "stride 99");
    expect_format_error(with_i32(kHeight, 4), "image too small for the convs");
    expect_format_error(with_i32(kNCameras, 0), "a state header over pixel weights");
  } else {
    expect_format_error(with_i32(kProprio, 0), "no cameras and no proprio");
    expect_format_error(with_i32(kNCameras, 1), "a pixel header over state weights");
  }
  // The header of this spec over another model's parameters (same tensor count, other shapes).
  {
    TdmpcSpec other = s;
    other.latent_dim += 2;
    TdmpcModel<float> m2 = random_model(other, 4);
    std::vector<uint8_t> b = encode_tdmpc_model(other, m2);
    put_i32(b, latent_at(s), s.latent_dim);
    expect_format_error(b, "parameters of another latent_dim");
  }
  // A spec that disagrees with the model is the caller's bug, not bad bytes.
  TdmpcSpec wrong = s;
  wrong.mlp_dim += 1;
  EXPECT_THROW(encode_tdmpc_model(wrong, m), std::invalid_argument);
}

TEST_P(TdmpcTransfer, RandomByteFlipsThrowOnlyFormatError) {
  const TdmpcSpec s = spec();
  TdmpcModel<float> m = random_model(s, 6);
  const std::vector<uint8_t> good = encode_tdmpc_model(s, m);
  const size_t header = blob_size_at(s) + 8 + 200;  // the spec, the blob's header, first tensor names
  std::mt19937 rng(123);
  std::mt19937 act_rng(1);
  int loaded = 0, refused = 0;
  std::vector<float> a(size_t(s.action_dim()));
  std::mt19937 obs_rng(2);
  const Obs obs = random_obs(s, obs_rng);
  for (int trial = 0; trial < 3000; ++trial) {
    std::vector<uint8_t> b = good;
    const int flips = 1 + int(rng() % 4);
    for (int f = 0; f < flips; ++f) {
      const size_t at = (rng() % 4 != 0) ? rng() % std::min(header, b.size()) : rng() % b.size();
      b[at] ^= uint8_t(1u << (rng() % 8));
    }
    try {
      TdmpcModel<float> back = decode_tdmpc_model(b);
      ++loaded;
      if (loaded % 50 == 1) {  // a loaded model (flips in the weights) still acts inside [-1, 1]
        TdmpcPolicy p(std::move(back), small_planner());
        p.act_policy(obs.images.data(), obs.proprio.data(), 0.f, act_rng, a.data());
        for (float x : a) EXPECT_TRUE(x >= -1.f && x <= 1.f);
      }
    } catch (const nn::FormatError&) {
      ++refused;
    }
  }
  EXPECT_GT(refused, 1000);
  EXPECT_GT(loaded, 0);
}

INSTANTIATE_TEST_SUITE_P(FromPixelsAndFromState, TdmpcTransfer, ::testing::Values(true, false),
                         [](const ::testing::TestParamInfo<bool>& i) { return i.param ? "Pixels" : "State"; });

TEST(TdmpcTransferSpec, ParamCountMatchesTheModelOnLiftSizes) {
  TdmpcSpec s;  // 2 x 64x64 cameras, 4 stride-2 convs of 32 filters, latent 50, enc 256, mlp 512
  s.obs.proprio_dim = 8;
  for (int mlp : {256, 512}) {
    s.mlp_dim = mlp;
    TdmpcModel<float> m(s);
    int64_t count = 0;
    for (auto* p : m.params()) count += p->value.size();
    EXPECT_EQ(tdmpc_param_count(s), count) << "mlp " << mlp;
  }
}

TEST(TdmpcTransferSpec, BadPlannerOptionsAreInvalidArgument) {
  TdmpcModel<float> m = random_model(state_spec(), 1);
  MppiOptions o = small_planner();
  o.elites = o.samples + 1;
  EXPECT_THROW(TdmpcPolicy::from_bytes(encode_tdmpc_model(state_spec(), m), o), std::invalid_argument);
  TdmpcPolicy p = TdmpcPolicy::from_bytes(encode_tdmpc_model(state_spec(), m), small_planner());
  PlanOptions po;
  po.horizon = small_planner().horizon + 1;
  std::mt19937 rng(1);
  std::vector<float> a(2), pr(6, 0.f);
  EXPECT_THROW(p.act(nullptr, pr.data(), po, true, rng, a.data()), std::invalid_argument);
}

}  // namespace
}  // namespace lane
