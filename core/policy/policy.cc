#include "core/policy/policy.h"

#include <cmath>
#include <cstring>
#include <string>

#include "core/nn/augment.h"
#include "core/nn/layers.h"

namespace lane {

bool PolicySpec::operator==(const PolicySpec& o) const {
  return n_cameras == o.n_cameras && height == o.height && width == o.width && proprio_dim == o.proprio_dim &&
         action_dim == o.action_dim && filters == o.filters && strides == o.strides &&
         feature_dim == o.feature_dim && hidden == o.hidden && hidden_layers == o.hidden_layers &&
         log_std_min == o.log_std_min && log_std_max == o.log_std_max && pixel_scale == o.pixel_scale &&
         pixel_offset == o.pixel_offset;
}

nn::Sequential<float> make_policy_encoder(const PolicySpec& s, const std::string& name) {
  nn::Sequential<float> net(name);
  if (!s.pixels()) return net;
  nn::ImageShape shape{s.height, s.width, s.image_channels()};
  int idx = 0;
  auto pfx = [&](int i) { return name + "." + std::to_string(i); };
  for (size_t i = 0; i < s.strides.size(); ++i) {
    auto conv = std::make_unique<nn::Conv2d<float>>(shape, s.filters, 3, s.strides[i], nn::Padding::kValid,
                                                    pfx(idx++) + ".conv");
    shape = conv->out_shape();
    if (shape.height < 1 || shape.width < 1) throw nn::ShapeError(name + ": image too small for the convs");
    net.add(std::move(conv));
    // LayerNorm over the channels of each pixel, then ReLU (paper 7.10: ReLU(LayerNorm(Conv2D))),
    // fused into one layer; idx still counts the ReLU, so parameter names are as before the fusion.
    net.emplace<nn::LayerNorm<float>>(shape.size(), shape.channels, kPolicyLayerNormEps, pfx(idx++) + ".ln", true);
    idx++;
  }
  net.emplace<nn::Flatten<float>>(shape.size());
  idx++;
  net.emplace<nn::Linear<float>>(shape.size(), s.feature_dim, pfx(idx++) + ".fc");
  net.emplace<nn::LayerNorm<float>>(s.feature_dim, s.feature_dim, kPolicyLayerNormEps, pfx(idx++) + ".ln");
  return net;
}

nn::Sequential<float> make_policy_actor(const PolicySpec& s, const std::string& name) {
  return nn::make_mlp<float>(name, s.head_input(), std::vector<int>(size_t(s.hidden_layers), s.hidden),
                             2 * s.action_dim);
}

void stack_cameras(const uint8_t* cams, int n_cameras, int height, int width, uint8_t* out) {
  const size_t pixels = size_t(height) * width, plane = pixels * 3;
  const int c_out = 3 * n_cameras;
  if (n_cameras == 2 && pixels >= 2) {
    // Two cameras (every task's): a pixel's 6 bytes as one 8-byte store from two 4-byte loads
    // (little-endian); the next pixel's store overwrites the 2 extra bytes, the last is by bytes.
    const uint8_t* a = cams;
    const uint8_t* b = cams + plane;
    for (size_t px = 0; px + 1 < pixels; ++px) {
      uint32_t ra, rb;
      std::memcpy(&ra, a + 3 * px, 4);
      std::memcpy(&rb, b + 3 * px, 4);
      const uint64_t v = (uint64_t(ra) & 0xffffffu) | (uint64_t(rb) & 0xffffffu) << 24;
      std::memcpy(out + 6 * px, &v, 8);
    }
    const size_t px = pixels - 1;
    for (int c = 0; c < 3; ++c) {
      out[6 * px + c] = a[3 * px + c];
      out[6 * px + 3 + c] = b[3 * px + c];
    }
    return;
  }
  for (int cam = 0; cam < n_cameras; ++cam) {
    const uint8_t* src = cams + cam * plane;
    for (size_t px = 0; px < size_t(height) * width; ++px) {
      uint8_t* dst = out + px * c_out + 3 * cam;
      dst[0] = src[3 * px];
      dst[1] = src[3 * px + 1];
      dst[2] = src[3 * px + 2];
    }
  }
}

namespace {

constexpr uint32_t kMagic = 0x4c504e4cu;  // "LNPL"


void check_spec(const PolicySpec& s) {
  auto bad = [](const std::string& what) { throw nn::FormatError("policy: bad spec: " + what); };
  if (s.n_cameras < 0 || s.n_cameras > 8) bad("n_cameras");
  if (s.pixels() && (s.height < 3 || s.height > 1024 || s.width < 3 || s.width > 1024)) bad("image size");
  if (s.proprio_dim < 0 || s.proprio_dim > 4096) bad("proprio_dim");
  if (s.action_dim < 1 || s.action_dim > 64) bad("action_dim");
  if (s.filters < 1 || s.filters > 1024 || s.strides.size() > 16) bad("convs");
  for (int st : s.strides)
    if (st < 1 || st > 4) bad("stride");
  if (s.feature_dim < 1 || s.feature_dim > 4096 || s.hidden < 1 || s.hidden > 16384) bad("widths");
  if (s.hidden_layers < 0 || s.hidden_layers > 16) bad("hidden_layers");
  if (s.head_input() < 1) bad("no input");
}

}  // namespace

void write_policy_spec(std::vector<uint8_t>& out, const PolicySpec& s) {
  for (int32_t v : {s.n_cameras, s.height, s.width, s.proprio_dim, s.action_dim, s.filters, s.feature_dim,
                    s.hidden, s.hidden_layers, int32_t(s.strides.size())})
    put_pod(out, v);
  for (int32_t st : s.strides) put_pod(out, st);
  for (float f : {s.log_std_min, s.log_std_max, s.pixel_scale, s.pixel_offset}) put_pod(out, f);
}

PolicySpec read_policy_spec(ByteReader& r) {
  PolicySpec s;
  for (int32_t* v : {&s.n_cameras, &s.height, &s.width, &s.proprio_dim, &s.action_dim, &s.filters, &s.feature_dim,
                     &s.hidden, &s.hidden_layers})
    *v = r.get<int32_t>();
  const int32_t n_strides = r.get<int32_t>();
  if (n_strides < 0 || n_strides > 16)
    throw nn::FormatError(std::string(r.what) + ": bad spec: stride count " + std::to_string(n_strides) +
                          " not in [0, 16]");
  s.strides.resize(size_t(n_strides));
  for (auto& st : s.strides) st = r.get<int32_t>();
  for (float* f : {&s.log_std_min, &s.log_std_max, &s.pixel_scale, &s.pixel_offset}) *f = r.get<float>();
  return s;
}

std::vector<uint8_t> encode_policy(const PolicySpec& s, const nn::ParamList<float>& ps) {
  std::vector<uint8_t> out;
  put_pod(out, kMagic);
  put_pod(out, kPolicyFormatVersion);
  write_policy_spec(out, s);
  std::vector<uint8_t> params = nn::serialize_params(ps);
  put_pod(out, uint64_t(params.size()));
  out.insert(out.end(), params.begin(), params.end());
  return out;
}

Policy::Policy(const PolicySpec& s)
    : spec_(s), encoder_(make_policy_encoder(s)), actor_(make_policy_actor(s)) {
  stacked_.resize(size_t(s.pixels() ? s.image_bytes() : 0));
  head_in_.resize(s.head_input(), 1);
}

Policy Policy::from_bytes(const uint8_t* data, size_t size) {
  ByteReader r{data, size, "policy"};
  if (r.get<uint32_t>() != kMagic) throw nn::FormatError("policy: bad magic");
  uint32_t version = r.get<uint32_t>();
  if (version != kPolicyFormatVersion)
    throw nn::FormatError("policy: format version " + std::to_string(version) + ", expected " +
                          std::to_string(kPolicyFormatVersion));
  PolicySpec s = read_policy_spec(r);
  check_spec(s);
  uint64_t n = r.get<uint64_t>();
  if (n != size - r.at) throw nn::FormatError("policy: parameter blob size mismatch");
  Policy p(s);
  nn::deserialize_params(data + r.at, size_t(n), nn::join(p.encoder_.params(), p.actor_.params()));
  return p;
}

const float* Policy::encode(const uint8_t* images) {
  const PolicySpec& s = spec_;
  if (!s.pixels()) throw nn::ShapeError("Policy::encode: a policy from state has no encoder");
  stack_cameras(images, s.n_cameras, s.height, s.width, stacked_.data());
  nn::images_to_batch(stacked_.data(), 1, s.image_bytes(), s.pixel_scale, s.pixel_offset, pixels_);
  return encoder_.forward(pixels_, enc_ws_).data();
}

void Policy::act(const uint8_t* images, const float* proprio, bool deterministic, std::mt19937& rng, float* action) {
  const PolicySpec& s = spec_;
  int row = 0;
  if (s.pixels()) {
    head_in_.topRows(s.feature_dim) = Eigen::Map<const nn::Matf>(encode(images), s.feature_dim, 1);
    row = s.feature_dim;
  }
  for (int i = 0; i < s.proprio_dim; ++i) head_in_(row + i, 0) = proprio[i];
  const nn::Matf& out = actor_.forward(head_in_, act_ws_);
  std::normal_distribution<float> n01(0.f, 1.f);
  for (int i = 0; i < s.action_dim; ++i) {
    float u = out(i, 0);
    if (!deterministic) {
      // log_std = lo + (hi - lo)(tanh(raw) + 1)/2, u = mu + exp(log_std) eps (as nn::TanhGaussian).
      float log_std = s.log_std_min + 0.5f * (s.log_std_max - s.log_std_min) * (std::tanh(out(s.action_dim + i, 0)) + 1.f);
      u += std::exp(log_std) * n01(rng);
    }
    float a = std::tanh(u);
    action[i] = std::isfinite(a) ? a : 0.f;
  }
}

}  // namespace lane
