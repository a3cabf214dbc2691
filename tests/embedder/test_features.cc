// Feature extractors: pixel downsampling, a tiny hand-written ONNX model, state, and bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <vector>

#include <unistd.h>

#include "core/nn/augment.h"
#include "core/policy/policy.h"
#include "core/store/policy_store.h"
#include "core/store/sqlite.h"
#include "embedder/features.h"
#include "tests/embedder/onnx_writer.h"

namespace lane::embedder {
namespace {

std::vector<uint8_t> image(int cams, int h, int w, uint8_t base) {
  std::vector<uint8_t> v(size_t(cams) * h * w * 3);
  for (size_t i = 0; i < v.size(); ++i) v[i] = uint8_t(base + i % 7);
  return v;
}

TEST(PixelFeatures, DownsamplesEachCameraByAreaMean) {
  FeatureSpec s;
  s.cameras = 2;
  s.pixel_size = 2;
  auto fx = make_feature_extractor(s);
  EXPECT_EQ(fx->dim(), 2 * 2 * 2 * 3);
  EXPECT_TRUE(fx->byte_exact());
  // Camera 0 is 4x4 with value 40 in its top-left 2x2 block and 0 elsewhere; camera 1 all 200.
  std::vector<uint8_t> img(2 * 4 * 4 * 3, 0);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 2; ++x)
      for (int c = 0; c < 3; ++c) img[(y * 4 + x) * 3 + c] = 40;
  for (size_t i = 48; i < img.size(); ++i) img[i] = 200;
  ObservationView o{2, 4, 4, img.data(), nullptr, 0};
  std::vector<float> f(size_t(fx->dim()));
  fx->extract(o, nullptr, f.data());
  EXPECT_FLOAT_EQ(f[0], 40.0f / 255);  // top-left pixel of camera 0: mean of the 2x2 block
  EXPECT_FLOAT_EQ(f[3], 0.0f);         // top-right
  EXPECT_FLOAT_EQ(f[12], 200.0f / 255);  // camera 1
  // embedder.camera = 1: only camera 1's block; camera 2 of 2 does not exist.
  s.camera = 1;
  auto wrist = make_feature_extractor(s);
  EXPECT_EQ(wrist->dim(), 2 * 2 * 3);
  std::vector<float> g(size_t(wrist->dim()));
  wrist->extract(o, nullptr, g.data());
  for (size_t i = 0; i < g.size(); ++i) EXPECT_FLOAT_EQ(g[i], f[12 + i]) << i;
  s.camera = 2;
  EXPECT_THROW(make_feature_extractor(s), FeatureError);
}

TEST(PixelFeatures, AugmentedViewsDifferButStayClose) {
  FeatureSpec s;
  s.cameras = 1;
  s.pixel_size = 8;
  s.aug_pad = 4;
  auto fx = make_feature_extractor(s);
  std::vector<uint8_t> img(32 * 32 * 3);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x)
      for (int c = 0; c < 3; ++c) img[(y * 32 + x) * 3 + c] = uint8_t(x * 8);
  ObservationView o{1, 32, 32, img.data(), nullptr, 0};
  std::vector<float> a(192), b(192);
  fx->extract(o, nullptr, a.data());
  std::mt19937 rng(5);
  double diff = 0;
  for (int k = 0; k < 8; ++k) {
    fx->extract(o, &rng, b.data());
    for (int i = 0; i < 192; ++i) diff += std::abs(a[i] - b[i]);
  }
  EXPECT_GT(diff, 0.1);             // the random shift changes the view
  EXPECT_LT(diff / (8 * 192), 0.2);  // but only by a few pixels
}

TEST(PixelFeatures, WrongCameraCountIsAnError) {
  FeatureSpec s;
  s.cameras = 2;
  auto fx = make_feature_extractor(s);
  auto img = image(1, 8, 8, 0);
  ObservationView o{1, 8, 8, img.data(), nullptr, 0};
  std::vector<float> f(size_t(fx->dim()));
  EXPECT_THROW(fx->extract(o, nullptr, f.data()), FeatureError);
}

TEST(OnnxFeatures, TinyModelMatchesHandComputation) {
  const int side = 4, out = 3, in = 3 * side * side;
  std::vector<float> w(size_t(in) * out), b{0.5f, -1.0f, 2.0f};
  for (int i = 0; i < in; ++i)
    for (int j = 0; j < out; ++j) w[size_t(i) * out + j] = float((i * 7 + j * 3) % 11) / 10.0f - 0.5f;
  const std::string path = ::testing::TempDir() + "lane_tiny.onnx";
  testing::write_linear_onnx(path, side, out, w, b);
  FeatureSpec s;
  s.kind = "onnx";
  s.cameras = 2;
  s.onnx_path = path;
  s.onnx_input = side;
  s.onnx_imagenet_norm = false;
  s.aug_pad = 0;
  auto fx = make_feature_extractor(s);
  ASSERT_EQ(fx->dim(), 2 * out);
  auto img = image(2, side, side, 10);
  ObservationView o{2, side, side, img.data(), nullptr, 0};
  std::vector<float> f(size_t(fx->dim()));
  fx->extract(o, nullptr, f.data());
  for (int cam = 0; cam < 2; ++cam)
    for (int j = 0; j < out; ++j) {
      // NCHW input x[c][y][x] = pixel / 255.
      double y = b[size_t(j)];
      for (int c = 0; c < 3; ++c)
        for (int py = 0; py < side; ++py)
          for (int px = 0; px < side; ++px) {
            const int flat = (c * side + py) * side + px;
            const double v = img[size_t(cam) * side * side * 3 + size_t(py * side + px) * 3 + c] / 255.0;
            y += v * w[size_t(flat) * out + j];
          }
      EXPECT_NEAR(f[size_t(cam * out + j)], y, 1e-4) << "camera " << cam << " output " << j;
    }
  std::remove(path.c_str());
}

// Bring-your-own features (docs/EMBEDDER.md): a small real conv model (Conv 3x3 stride 2 + Relu,
// GlobalAveragePool) with the ImageNet normalisation and a resize from the camera size, against
// the same computed by hand: each camera resized to onnx_input (here 2x down, bilinear: the mean
// of each 2x2 block, rounded to uint8 as OpenCV's fixed-point resize does), / 255, (x - mean) /
// std per channel, NCHW.
TEST(OnnxFeatures, ConvModelWithImagenetNormMatchesHandComputation) {
  const int cam = 16, side = 8, filters = 4, k = 3, stride = 2, o = (side - k) / stride + 1;
  testing::ConvLayer l;
  l.out = filters, l.k = k, l.stride = stride;
  for (int i = 0; i < filters * 3 * k * k; ++i) l.w.push_back(float((i * 5) % 13) / 13.0f - 0.45f);
  l.b = {0.1f, -0.2f, 0.3f, 0.0f};
  const std::string path = ::testing::TempDir() + "lane_conv.onnx";
  testing::write_conv_onnx(path, side, {l});
  FeatureSpec s;
  s.kind = "onnx";
  s.cameras = 2;
  s.onnx_path = path;
  s.onnx_input = side;
  s.onnx_imagenet_norm = true;
  s.aug_pad = 0;
  auto fx = make_feature_extractor(s);
  ASSERT_EQ(fx->dim(), 2 * filters);
  std::vector<uint8_t> img(size_t(2) * cam * cam * 3);
  std::mt19937 rng(5);
  for (auto& p : img) p = uint8_t(rng() % 256);
  ObservationView v{2, cam, cam, img.data(), nullptr, 0};
  std::vector<float> f(size_t(fx->dim()));
  fx->extract(v, nullptr, f.data());
  EXPECT_GT(*std::max_element(f.begin(), f.end()), 0.05f) << "every feature 0: the check would prove little";
  EXPECT_GT(std::count_if(f.begin(), f.end(), [](float z) { return z > 0; }), 4);
  const double mean[3] = {0.485, 0.456, 0.406}, sd[3] = {0.229, 0.224, 0.225};
  for (int c0 = 0; c0 < 2; ++c0) {
    auto x = [&](int c, int y, int xx) {  // the normalised input at (c, y, x) of the 8 x 8 blob
      double sum = 0;
      for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx)
          sum += img[size_t(c0) * cam * cam * 3 + size_t((2 * y + dy) * cam + 2 * xx + dx) * 3 + size_t(c)];
      return (std::floor(sum / 4 + 0.5) / 255.0 - mean[c]) / sd[c];
    };
    for (int m = 0; m < filters; ++m) {
      double gap = 0;
      for (int oy = 0; oy < o; ++oy)
        for (int ox = 0; ox < o; ++ox) {
          double a = l.b[size_t(m)];
          for (int c = 0; c < 3; ++c)
            for (int ky = 0; ky < k; ++ky)
              for (int kx = 0; kx < k; ++kx)
                a += l.w[size_t(((m * 3 + c) * k + ky) * k + kx)] * x(c, oy * stride + ky, ox * stride + kx);
          gap += std::max(0.0, a);
        }
      EXPECT_NEAR(f[size_t(c0 * filters + m)], gap / (o * o), 1e-4) << "camera " << c0 << " filter " << m;
    }
  }
  std::remove(path.c_str());
}

TEST(OnnxFeatures, FileThatDoesNotLoadIsAClearError) {
  const std::string path = ::testing::TempDir() + "lane_garbage.onnx";
  std::ofstream(path) << "this is not a protobuf";
  FeatureSpec s;
  s.kind = "onnx";
  s.onnx_path = path;
  try {
    make_feature_extractor(s);
    FAIL() << "expected FeatureError";
  } catch (const FeatureError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot load model"), std::string::npos) << e.what();
  }
  s.onnx_path = "/nonexistent/model.onnx";
  EXPECT_THROW(make_feature_extractor(s), FeatureError);
  std::remove(path.c_str());
}

TEST(StateFeatures, CopiesStateAndRejectsNaNAndSize) {
  FeatureSpec s;
  s.kind = "state";
  s.state_dim = 2;
  auto fx = make_feature_extractor(s);
  float st[2] = {1.5f, -2.0f}, f[2];
  fx->extract({0, 0, 0, nullptr, st, 2}, nullptr, f);
  EXPECT_EQ(f[0], 1.5f);
  EXPECT_EQ(f[1], -2.0f);
  st[1] = NAN;
  EXPECT_THROW(fx->extract({0, 0, 0, nullptr, st, 2}, nullptr, f), FeatureError);
  EXPECT_THROW(fx->extract({0, 0, 0, nullptr, st, 1}, nullptr, f), FeatureError);
  s.kind = "nope";
  EXPECT_THROW(make_feature_extractor(s), FeatureError);
}

// `policy` features: the encoder of a policy stored in a run database, loaded by version, equal to
// the same nets run by hand (cameras stacked to HWC, scaled, encoded); bad databases and
// observations are one-line FeatureErrors.
TEST(PolicyFeatures, RunTheStoredPolicysEncoder) {
  PolicySpec ps;
  ps.height = ps.width = 12;
  ps.filters = 4;
  ps.strides = {2, 1};
  ps.feature_dim = 5;
  ps.hidden = 8;
  ps.action_dim = 2;
  std::mt19937 rng(3);
  auto enc = make_policy_encoder(ps), actor = make_policy_actor(ps);
  enc.init(rng);
  actor.init(rng);
  auto enc2 = make_policy_encoder(ps);  // version 2: other weights
  enc2.init(rng);
  const std::string path = ::testing::TempDir() + "policy_features_" + std::to_string(::getpid()) + ".db";
  std::remove(path.c_str());
  {
    Db db(path);
    save_policy(db, {1, 0, 10, 20, encode_policy(ps, nn::join(enc.params(), actor.params()))}, 5);
    save_policy(db, {2, 0, 20, 40, encode_policy(ps, nn::join(enc2.params(), actor.params()))}, 5);
  }
  FeatureSpec s;
  s.kind = "policy";
  s.policy_db = path;
  s.policy_version = 1;
  s.aug_pad = 0;
  auto fx = make_feature_extractor(s);
  ASSERT_EQ(fx->dim(), 5);
  const std::vector<uint8_t> img = image(2, 12, 12, 30);
  std::vector<uint8_t> stacked(img.size());
  stack_cameras(img.data(), 2, 12, 12, stacked.data());
  nn::Matf x;
  nn::images_to_batch(stacked.data(), 1, ps.image_bytes(), ps.pixel_scale, ps.pixel_offset, x);
  nn::Sequential<float>::Workspace ws;
  const nn::Matf want = enc.forward(x, ws);
  std::vector<float> f(5);
  fx->extract({2, 12, 12, img.data(), nullptr, 0}, nullptr, f.data());
  for (int i = 0; i < 5; ++i) EXPECT_FLOAT_EQ(f[size_t(i)], want(i, 0)) << i;
  // The newest version by default: encoder 2's output.
  s.policy_version = -1;
  std::vector<float> f2(5);
  make_feature_extractor(s)->extract({2, 12, 12, img.data(), nullptr, 0}, nullptr, f2.data());
  const nn::Matf want2 = enc2.forward(x, ws);
  for (int i = 0; i < 5; ++i) EXPECT_FLOAT_EQ(f2[size_t(i)], want2(i, 0)) << i;
  // Augmented (rng given, pad 2): each camera shifted, so the features move.
  s.aug_pad = 2;
  auto aug = make_feature_extractor(s);
  std::mt19937 arng(5);
  aug->extract({2, 12, 12, img.data(), nullptr, 0}, &arng, f2.data());
  double moved = 0;
  for (int i = 0; i < 5; ++i) moved += std::abs(f2[size_t(i)] - want2(i, 0));
  EXPECT_GT(moved, 1e-4);
  // Bad input.
  EXPECT_THROW(aug->extract({1, 12, 12, img.data(), nullptr, 0}, nullptr, f.data()), FeatureError);  // cameras
  EXPECT_THROW(aug->extract({2, 10, 10, img.data(), nullptr, 0}, nullptr, f.data()), FeatureError);  // size
  s.policy_version = 7;
  EXPECT_THROW(make_feature_extractor(s), FeatureError);  // no such version
  s.policy_version = -1;
  s.camera = 1;
  EXPECT_THROW(make_feature_extractor(s), FeatureError);  // the encoder reads both cameras
  s.camera = -1;
  s.cameras = 3;
  EXPECT_THROW(make_feature_extractor(s), FeatureError);  // the policy reads 2
  s.cameras = 2;
  s.policy_db = path + ".missing";
  EXPECT_THROW(make_feature_extractor(s), FeatureError);
  EXPECT_FALSE(std::ifstream(s.policy_db).good());  // never created by a read
  std::remove(path.c_str());
}

}  // namespace
}  // namespace lane::embedder
