// Frozen feature extractors w = F(f(o)) of the LaNE embedder (paper Eq. 3), one interface chosen
// in config: `pixels` (both cameras downsampled with OpenCV after the random shift), `onnx` (any
// ONNX model OpenCV's DNN module runs, applied per camera, outputs concatenated, e.g. DINOv2) and
// `state` (proprio / true state, for tests) and `policy` (the conv encoder of a policy stored in a
// run database: the learner's own features, both cameras). An extractor is used by one thread at
// a time.
#pragma once

#include <cstdint>
#include <memory>
#include <random>
#include <stdexcept>
#include <string>

namespace lane::embedder {

// Bad input: wrong image / feature sizes, an ONNX file that does not load, non-finite features.
struct FeatureError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// One observation as carried by lane::transition_t: n_cameras HWC uint8 RGB images back to back.
struct ObservationView {
  int n_cameras = 0, height = 0, width = 0;
  const uint8_t* images = nullptr;  // n_cameras * height * width * 3 bytes
  const float* proprio = nullptr;
  int proprio_dim = 0;
};

struct FeatureSpec {
  std::string kind = "pixels";  // pixels | onnx | state | policy
  int cameras = 2;              // cameras every observation must carry (pixels, onnx)
  int camera = -1;              // pixels, onnx: -1 uses every camera, k only camera k (0 front, 1 wrist)
  int used_cameras() const { return camera < 0 ? cameras : 1; }
  int source_camera(int c) const { return camera < 0 ? c : camera; }  // observation camera of feature block c
  int pixel_size = 16;          // pixels: each camera resized to pixel_size^2 x 3 (2 cams: 1536 dims)
  int aug_pad = 4;              // random-shift pad in source pixels (DrQ); 0 = no augmentation
  std::string onnx_path;        // onnx: model file
  int onnx_input = 224;         // onnx: square input size (NCHW float RGB)
  bool onnx_imagenet_norm = true;  // onnx: (x/255 - mean) / std with ImageNet statistics
  int state_dim = 0;            // state: proprio dims expected (> 0)
  std::string policy_db;        // policy: run database whose `policies` table holds the policy
  int64_t policy_version = -1;  // policy: its version (-1: the newest)
};

class FeatureExtractor {
 public:
  virtual ~FeatureExtractor() = default;
  virtual std::string kind() const = 0;
  virtual int dim() const = 0;
  // true when every feature is k/255 for an integer k (the cache may then store bytes).
  virtual bool byte_exact() const { return false; }
  // Writes dim() floats to out. With rng, applies the random-shift augmentation f(o) first.
  // Throws FeatureError on a size mismatch or non-finite features.
  virtual void extract(const ObservationView& obs, std::mt19937* rng, float* out) = 0;
};

// Throws FeatureError (the ONNX model or the policy does not load, unknown kind, bad sizes).
std::unique_ptr<FeatureExtractor> make_feature_extractor(const FeatureSpec& spec);

// Throws FeatureError naming `what` when any of the n values is NaN or infinite.
void check_finite(const float* v, int n, const char* what);

}  // namespace lane::embedder
