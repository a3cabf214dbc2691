// The actor's policy as bytes and back: the network spec, the builders of the pixel encoder and
// the actor head (shared by learner and actor so parameter names always match), and Policy, which
// runs pi(a | o) from a LANE_POLICY payload. A Policy owns its nets and scratch buffers; it is
// single-threaded (act() reuses its buffers), cheap to move, and never allocates in its own code
// per call once the first act() has sized the buffers.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "core/policy/byte_io.h"
#include "core/nn/sequential.h"
#include "core/nn/serialize.h"

namespace lane {

// Shapes of the policy networks (paper 7.10). n_cameras == 0 means "from state": the actor head
// reads the proprio vector directly (tests, tiny tasks). Otherwise the cameras (each H x W x 3
// uint8 HWC, in order) are stacked to one H x W x (3 n_cameras) image, scaled by
// pixel_scale, shifted by pixel_offset, encoded to feature_dim, and proprio (if any) is appended.
struct PolicySpec {
  int32_t n_cameras = 2;
  int32_t height = 64;
  int32_t width = 64;
  int32_t proprio_dim = 0;
  int32_t action_dim = 7;
  int32_t filters = 32;                 // conv channels
  std::vector<int32_t> strides{2, 2, 2, 2};  // one 3x3 conv per entry (paper: 4, all stride 2)
  int32_t feature_dim = 32;             // Linear -> LayerNorm output of the encoder
  int32_t hidden = 256;                 // MLP width (paper: 1024)
  int32_t hidden_layers = 2;
  float log_std_min = -10.f, log_std_max = 2.f;  // DrQ's squashed log-std range
  float pixel_scale = 1.f / 255.f, pixel_offset = -0.5f;

  bool pixels() const { return n_cameras > 0; }
  int image_channels() const { return 3 * n_cameras; }
  int64_t image_bytes() const { return int64_t(n_cameras) * height * width * 3; }
  // Input width of the actor and (with action_dim added) the critic heads.
  int head_input() const { return (pixels() ? feature_dim : 0) + proprio_dim; }
  bool operator==(const PolicySpec& o) const;
};

// The epsilon of every LayerNorm in the policy nets.
constexpr float kPolicyLayerNormEps = 1e-5f;

// Encoder of paper 7.10: per conv ReLU(LayerNorm_over_channels(Conv3x3(stride))), Flatten,
// LayerNorm(Linear(feature_dim)). Valid padding. Net name "encoder".
nn::Sequential<float> make_policy_encoder(const PolicySpec& s, const std::string& name = "encoder");
// Actor head: head_input -> hidden x hidden_layers (ReLU) -> 2 action_dim (mean, raw log-std).
nn::Sequential<float> make_policy_actor(const PolicySpec& s, const std::string& name = "actor");

// cams: n_cameras x H x W x 3 (camera-major, as transition_t / Batch) -> out: H x W x 3n (HWC).
void stack_cameras(const uint8_t* cams, int n_cameras, int height, int width, uint8_t* out);

// The spec's fields as the network payloads carry them, after their magic and version (LNPL
// here, TD-MPC's LNTM): the i32 fields, the stride count and strides, the four floats.
// read_policy_spec bounds the stride count (<= 16); the caller checks the rest.
void write_policy_spec(std::vector<uint8_t>& out, const PolicySpec& s);
PolicySpec read_policy_spec(ByteReader& r);

// Payload layout (little-endian): "LNPL" | u32 version (=1) | spec fields | u64 n | n bytes of
// nn::serialize_params(encoder params ++ actor params). Throws nn::FormatError on bad bytes.
constexpr uint32_t kPolicyFormatVersion = 1;
std::vector<uint8_t> encode_policy(const PolicySpec& spec, const nn::ParamList<float>& encoder_and_actor);

class Policy {
 public:
  // Builds the nets from the spec in the bytes and loads their parameters (nn::FormatError on
  // anything inconsistent: nothing half-loaded is returned).
  static Policy from_bytes(const uint8_t* data, size_t size);
  static Policy from_bytes(const std::vector<uint8_t>& b) { return from_bytes(b.data(), b.size()); }

  const PolicySpec& spec() const { return spec_; }
  // Encoder then actor parameters, in encode_policy's order (for exporting the nets; writing
  // through the pointers changes the policy).
  nn::ParamList<float> params() { return nn::join(encoder_.params(), actor_.params()); }
  // images: spec.image_bytes() bytes (ignored when !pixels()); proprio: spec.proprio_dim floats
  // (may be null when 0). Writes action_dim floats in [-1, 1] to action: tanh(mu) when
  // deterministic, else tanh(mu + std * eps), eps ~ N(0, I) from rng.
  void act(const uint8_t* images, const float* proprio, bool deterministic, std::mt19937& rng, float* action);
  // Convenience (allocates the returned vector; use the overload above in control loops).
  std::vector<float> act(const uint8_t* images, const float* proprio, bool deterministic, std::mt19937& rng) {
    std::vector<float> a(size_t(spec_.action_dim));
    act(images, proprio, deterministic, rng, a.data());
    return a;
  }
  // The encoder's output for one observation (spec.feature_dim floats, valid until the next call;
  // pixels() policies only): the learner's features, for the embedder's `policy` features.
  const float* encode(const uint8_t* images);

 private:
  explicit Policy(const PolicySpec& s);
  PolicySpec spec_;
  nn::Sequential<float> encoder_, actor_;
  nn::Sequential<float>::Workspace enc_ws_, act_ws_;
  std::vector<uint8_t> stacked_;
  nn::Matf pixels_, head_in_;
};

}  // namespace lane
