#include "embedder/features.h"

#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <filesystem>
#include <optional>
#include <vector>

#include "core/nn/augment.h"
#include "core/policy/policy.h"
#include "core/store/policy_store.h"
#include "core/store/sqlite.h"

namespace lane::embedder {

void check_finite(const float* v, int n, const char* what) {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) throw FeatureError(std::string(what) + ": non-finite value at index " + std::to_string(i));
}

namespace {

void check_camera(const FeatureSpec& s) {
  if (s.camera >= s.cameras)
    throw FeatureError("camera " + std::to_string(s.camera) + " selected of " + std::to_string(s.cameras) + " cameras");
}

void check_images(const ObservationView& o, int cameras) {
  if (o.n_cameras != cameras)
    throw FeatureError("observation has " + std::to_string(o.n_cameras) + " cameras, features expect " +
                       std::to_string(cameras));
  if (o.height <= 0 || o.width <= 0 || o.images == nullptr)
    throw FeatureError("observation has no images (" + std::to_string(o.height) + "x" + std::to_string(o.width) + ")");
}

// Camera c of the observation, randomly shifted when rng is given (f(o) of Eq. 3).
cv::Mat camera_image(const ObservationView& o, int c, int pad, std::mt19937* rng, std::vector<uint8_t>& buf) {
  const size_t bytes = size_t(o.height) * o.width * 3;
  const uint8_t* src = o.images + bytes * c;
  if (rng && pad > 0) {
    buf.resize(bytes);
    nn::random_shift(src, buf.data(), 1, o.height, o.width, 3, pad, *rng);
    src = buf.data();
  }
  return cv::Mat(o.height, o.width, CV_8UC3, const_cast<uint8_t*>(src));
}

class PixelFeatures : public FeatureExtractor {
 public:
  explicit PixelFeatures(const FeatureSpec& s) : s_(s) {
    if (s.cameras <= 0 || s.pixel_size <= 0) throw FeatureError("pixels: cameras and pixel_size must be > 0");
    check_camera(s);
  }
  std::string kind() const override { return "pixels"; }
  int dim() const override { return s_.used_cameras() * s_.pixel_size * s_.pixel_size * 3; }
  bool byte_exact() const override { return true; }
  void extract(const ObservationView& o, std::mt19937* rng, float* out) override {
    check_images(o, s_.cameras);
    const int per = s_.pixel_size * s_.pixel_size * 3;
    for (int c = 0; c < s_.used_cameras(); ++c) {
      cv::Mat img = camera_image(o, s_.source_camera(c), s_.aug_pad, rng, buf_);
      cv::resize(img, small_, cv::Size(s_.pixel_size, s_.pixel_size), 0, 0, cv::INTER_AREA);
      const uint8_t* p = small_.ptr<uint8_t>(0);
      for (int i = 0; i < per; ++i) out[c * per + i] = float(p[i]) / 255.0f;
    }
  }

 private:
  FeatureSpec s_;
  std::vector<uint8_t> buf_;
  cv::Mat small_;
};

class OnnxFeatures : public FeatureExtractor {
 public:
  explicit OnnxFeatures(const FeatureSpec& s) : s_(s) {
    if (s.onnx_input <= 0) throw FeatureError("onnx: onnx_input must be > 0");
    check_camera(s);
    try {
      net_ = cv::dnn::readNetFromONNX(s.onnx_path);
    } catch (const cv::Exception& e) {
      throw FeatureError("onnx: cannot load model '" + s.onnx_path + "': " + first_line(e.what()));
    }
    if (net_.empty()) throw FeatureError("onnx: cannot load model '" + s.onnx_path + "'");
    net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
    // One dummy forward to learn the output size.
    cv::Mat probe(s.onnx_input, s.onnx_input, CV_8UC3, cv::Scalar(128, 128, 128));
    per_camera_ = static_cast<int>(run(probe).total());
    if (per_camera_ <= 0) throw FeatureError("onnx: model '" + s.onnx_path + "' produced no output");
  }
  std::string kind() const override { return "onnx"; }
  int dim() const override { return s_.used_cameras() * per_camera_; }
  void extract(const ObservationView& o, std::mt19937* rng, float* out) override {
    check_images(o, s_.cameras);
    for (int c = 0; c < s_.used_cameras(); ++c) {
      cv::Mat y = run(camera_image(o, s_.source_camera(c), s_.aug_pad, rng, buf_));
      if (static_cast<int>(y.total()) != per_camera_)
        throw FeatureError("onnx: output size changed from " + std::to_string(per_camera_) + " to " +
                           std::to_string(y.total()));
      const float* p = y.ptr<float>();
      std::copy(p, p + per_camera_, out + size_t(c) * per_camera_);
    }
    check_finite(out, dim(), "onnx features");
  }

 private:
  static std::string first_line(const std::string& s) {
    auto n = s.find_first_not_of("\n ");
    auto e = s.find('\n', n == std::string::npos ? 0 : n);
    return s.substr(n == std::string::npos ? 0 : n, e == std::string::npos ? std::string::npos : e - n);
  }
  cv::Mat run(const cv::Mat& rgb) {
    cv::Mat blob = cv::dnn::blobFromImage(rgb, 1.0 / 255.0, cv::Size(s_.onnx_input, s_.onnx_input), cv::Scalar(),
                                          /*swapRB=*/false, /*crop=*/false, CV_32F);
    if (s_.onnx_imagenet_norm) {
      static const float kMean[3] = {0.485f, 0.456f, 0.406f}, kStd[3] = {0.229f, 0.224f, 0.225f};
      const size_t plane = size_t(s_.onnx_input) * s_.onnx_input;
      float* p = blob.ptr<float>();
      for (int c = 0; c < 3; ++c)
        for (size_t i = 0; i < plane; ++i) p[c * plane + i] = (p[c * plane + i] - kMean[c]) / kStd[c];
    }
    try {
      net_.setInput(blob);
      return net_.forward().clone();
    } catch (const cv::Exception& e) {
      throw FeatureError("onnx: forward failed: " + first_line(e.what()));
    }
  }
  FeatureSpec s_;
  cv::dnn::Net net_;
  int per_camera_ = 0;
  std::vector<uint8_t> buf_;
};

class StateFeatures : public FeatureExtractor {
 public:
  explicit StateFeatures(const FeatureSpec& s) : s_(s) {
    if (s.state_dim <= 0) throw FeatureError("state: state_dim must be > 0");
  }
  std::string kind() const override { return "state"; }
  int dim() const override { return s_.state_dim; }
  void extract(const ObservationView& o, std::mt19937*, float* out) override {
    if (o.proprio_dim != s_.state_dim || o.proprio == nullptr)
      throw FeatureError("state: observation has " + std::to_string(o.proprio_dim) + " state dims, expected " +
                         std::to_string(s_.state_dim));
    check_finite(o.proprio, o.proprio_dim, "state features");
    std::copy(o.proprio, o.proprio + o.proprio_dim, out);
  }

 private:
  FeatureSpec s_;
};

// The learner's conv encoder (core/policy/policy.h), loaded once from a run database's `policies` table:
// both cameras stacked, each randomly shifted when rng is given, encoded to the policy's
// feature_dim (Linear -> LayerNorm). Frozen: it is the policy of one version.
class PolicyFeatures : public FeatureExtractor {
 public:
  explicit PolicyFeatures(const FeatureSpec& s) : s_(s), policy_(load(s)) {
    const PolicySpec& p = policy_.spec();
    if (!p.pixels()) throw FeatureError("policy: the stored policy reads state, it has no image encoder");
    if (p.n_cameras != s.cameras)
      throw FeatureError("policy: the stored policy reads " + std::to_string(p.n_cameras) + " cameras, features expect " +
                         std::to_string(s.cameras));
    if (s.camera >= 0) throw FeatureError("policy: the encoder reads every camera (embedder.camera must be -1)");
  }
  std::string kind() const override { return "policy"; }
  int dim() const override { return policy_.spec().feature_dim; }
  void extract(const ObservationView& o, std::mt19937* rng, float* out) override {
    check_images(o, s_.cameras);
    const PolicySpec& p = policy_.spec();
    if (o.height != p.height || o.width != p.width)
      throw FeatureError("policy: observation images are " + std::to_string(o.height) + "x" + std::to_string(o.width) +
                         ", the policy reads " + std::to_string(p.height) + "x" + std::to_string(p.width));
    const uint8_t* images = o.images;
    if (rng && s_.aug_pad > 0) {
      const size_t bytes = size_t(o.height) * o.width * 3;
      buf_.resize(bytes * size_t(o.n_cameras));
      for (int c = 0; c < o.n_cameras; ++c)
        nn::random_shift(o.images + bytes * c, buf_.data() + bytes * c, 1, o.height, o.width, 3, s_.aug_pad, *rng);
      images = buf_.data();
    }
    const float* f = policy_.encode(images);
    std::copy(f, f + dim(), out);
    check_finite(out, dim(), "policy features");
  }

 private:
  static Policy load(const FeatureSpec& s) {
    if (s.policy_db.empty() || !std::filesystem::is_regular_file(s.policy_db))
      throw FeatureError("policy: no run database '" + s.policy_db + "' (embedder.policy_db)");
    try {
      Db db(s.policy_db);
      std::optional<PolicyRow> row = load_policy(db, s.policy_version);
      if (!row)
        throw FeatureError("policy: '" + s.policy_db + "' stores no policy" +
                           (s.policy_version >= 0 ? " of version " + std::to_string(s.policy_version) : ""));
      return Policy::from_bytes(row->payload);
    } catch (const StorageError& e) {
      throw FeatureError(std::string("policy: ") + e.what());
    } catch (const nn::FormatError& e) {
      throw FeatureError(std::string("policy: ") + e.what());
    }
  }
  FeatureSpec s_;
  Policy policy_;
  std::vector<uint8_t> buf_;
};

}  // namespace

std::unique_ptr<FeatureExtractor> make_feature_extractor(const FeatureSpec& spec) {
  if (spec.kind == "pixels") return std::make_unique<PixelFeatures>(spec);
  if (spec.kind == "onnx") return std::make_unique<OnnxFeatures>(spec);
  if (spec.kind == "state") return std::make_unique<StateFeatures>(spec);
  if (spec.kind == "policy") return std::make_unique<PolicyFeatures>(spec);
  throw FeatureError("unknown feature extractor '" + spec.kind + "' (pixels, onnx, state, policy)");
}

}  // namespace lane::embedder
