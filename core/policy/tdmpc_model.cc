#include "core/policy/tdmpc_model.h"

#include <Eigen/QR>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "core/nn/serialize.h"

namespace lane {

namespace {

template <class T>
using Net = nn::Sequential<T>;

// Linear, ELU, Linear, (ELU, Linear)...: MoDem's h.mlp (ELU between layers, none after the last).
template <class T>
Net<T> elu_mlp(const std::string& name, int in, const std::vector<int>& hidden, int out) {
  return nn::make_mlp<T>(name, in, hidden, out, nn::Act::kElu);
}

// MoDem's h.q: Linear, LayerNorm, Tanh, Linear, ELU, Linear.
template <class T>
Net<T> q_net(const std::string& name, int in, int hidden) {
  Net<T> net(name);
  net.template emplace<nn::Linear<T>>(in, hidden, name + ".0.fc");
  net.template emplace<nn::LayerNorm<T>>(hidden, hidden, T(1e-5), name + ".1.ln");
  net.template emplace<nn::Activation<T>>(nn::Act::kTanh, hidden);
  net.template emplace<nn::Linear<T>>(hidden, hidden, name + ".3.fc");
  net.template emplace<nn::Activation<T>>(nn::Act::kElu, hidden);
  net.template emplace<nn::Linear<T>>(hidden, 1, name + ".5.fc");
  return net;
}

// The learner's conv family (core/policy/policy.cc's encoder) ending in Linear -> latent, no LayerNorm.
template <class T>
Net<T> conv_net(const std::string& name, const PolicySpec& s, int latent) {
  Net<T> net(name);
  nn::ImageShape shape{s.height, s.width, s.image_channels()};
  int idx = 0;
  auto pfx = [&](int i) { return name + "." + std::to_string(i); };
  for (int stride : s.strides) {
    auto conv = std::make_unique<nn::Conv2d<T>>(shape, s.filters, 3, stride, nn::Padding::kValid, pfx(idx++) + ".conv");
    shape = conv->out_shape();
    if (shape.height < 1 || shape.width < 1) throw nn::ShapeError(name + ": image too small for the convs");
    net.add(std::move(conv));
    net.template emplace<nn::LayerNorm<T>>(shape.size(), shape.channels, T(kPolicyLayerNormEps), pfx(idx++) + ".ln",
                                           true);
  }
  net.template emplace<nn::Flatten<T>>(shape.size());
  net.template emplace<nn::Linear<T>>(shape.size(), latent, pfx(idx + 1) + ".fc");
  return net;
}

// W (rows, cols) orthogonal (rows or columns orthonormal, whichever fit) times gain, as
// torch.nn.init.orthogonal_: QR of a Gaussian matrix with the signs of R's diagonal.
template <class T>
void orthogonal_fill(nn::Mat<T>& w, T gain, std::mt19937& rng) {
  const Eigen::Index r = w.rows(), c = w.cols();
  const bool tall = r >= c;
  Eigen::MatrixXd g(tall ? r : c, tall ? c : r);
  std::normal_distribution<double> n(0, 1);
  for (Eigen::Index i = 0; i < g.size(); ++i) g.data()[i] = n(rng);
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(g);
  Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(g.rows(), g.cols());
  const Eigen::MatrixXd rr = qr.matrixQR().topRows(g.cols()).template triangularView<Eigen::Upper>();
  for (Eigen::Index j = 0; j < q.cols(); ++j)
    if (rr(j, j) < 0) q.col(j) *= -1;
  if (tall)
    w = (gain * q).template cast<T>();
  else
    w = (gain * q.transpose()).template cast<T>();
}

template <class T>
void init_net(Net<T>& net, std::mt19937& rng) {
  for (size_t i = 0; i < net.size(); ++i) {
    auto& l = net.layer(i);
    if (auto* lin = dynamic_cast<nn::Linear<T>*>(&l)) {
      orthogonal_fill(lin->weight().value, T(1), rng);
      lin->bias().value.setZero();
    } else if (auto* conv = dynamic_cast<nn::Conv2d<T>*>(&l)) {
      orthogonal_fill(conv->weight().value, T(std::sqrt(2.0)), rng);
      conv->bias().value.setZero();
    } else {
      l.init(rng);  // LayerNorm: gamma 1, beta 0
    }
  }
}

template <class T>
void zero_last(Net<T>& net) {
  auto& last = dynamic_cast<nn::Linear<T>&>(net.layer(net.size() - 1));
  last.weight().value.setZero();
  last.bias().value.setZero();
}

}  // namespace

template <class T>
void pi_action(const nn::Mat<T>& out, T std, const nn::Mat<T>& eps, nn::Mat<T>& action, T clip) {
  action = out.array().tanh().matrix();
  if (std <= T(0)) return;
  const T lo = T(-1) + T(1e-6), hi = T(1) - T(1e-6);
  action = (action.array() + (std * eps.array()).cwiseMax(-clip).cwiseMin(clip)).cwiseMax(lo).cwiseMin(hi).matrix();
}

template <class T>
void pi_action_backward(const nn::Mat<T>& out, const nn::Mat<T>& daction, nn::Mat<T>& dout) {
  dout = (daction.array() * (T(1) - out.array().tanh().square())).matrix();
}

template <class T>
TdmpcModel<T>::TdmpcModel(const TdmpcSpec& s, const std::string& prefix) : s_(s) {
  if (s.latent_dim < 1 || s.enc_dim < 1 || s.mlp_dim < 1 || s.obs.action_dim < 1)
    throw nn::ShapeError("tdmpc model: latent_dim, enc_dim, mlp_dim and action_dim must be >= 1");
  if (!s.pixels() && s.obs.proprio_dim < 1) throw nn::ShapeError("tdmpc model: no cameras and no proprio");
  const int L = s.latent_dim, A = s.obs.action_dim, M = s.mlp_dim, E = s.enc_dim;
  if (s.pixels()) {
    conv_ = conv_net<T>(prefix + "conv", s.obs, L);
    fuse_ = elu_mlp<T>(prefix + "fuse", L, {E}, L);
  }
  if (s.obs.proprio_dim > 0) state_ = elu_mlp<T>(prefix + "state", s.obs.proprio_dim, {E}, L);
  d_ = elu_mlp<T>(prefix + "dynamics", L + A, {M, M}, L);
  r_ = elu_mlp<T>(prefix + "reward", L + A, {M, M}, 1);
  q1_ = q_net<T>(prefix + "q1", L + A, M);
  q2_ = q_net<T>(prefix + "q2", L + A, M);
  pi_ = elu_mlp<T>(prefix + "pi", L, {M, M}, A);
}

template <class T>
void TdmpcModel<T>::init(std::mt19937& rng) {
  for (Net* n : {&conv_, &state_, &fuse_, &d_, &r_, &q1_, &q2_, &pi_}) init_net(*n, rng);
  zero_last(r_);
  zero_last(q1_);
  zero_last(q2_);
}

template <class T>
nn::ParamList<T> TdmpcModel<T>::encoder_params() {
  return nn::join(conv_.params(), nn::join(state_.params(), fuse_.params()));
}

template <class T>
nn::ParamList<T> TdmpcModel<T>::params() {
  nn::ParamList<T> ps = encoder_params();
  for (Net* n : {&d_, &r_, &q1_, &q2_, &pi_}) ps = nn::join(ps, n->params());
  return ps;
}

template <class T>
const nn::Mat<T>& TdmpcModel<T>::encode(const nn::Mat<T>& pixels, const nn::Mat<T>& proprio, EncodeWs& ws) const {
  if (!s_.pixels()) return state_.forward(proprio, ws.state);
  ws.sum = conv_.forward(pixels, ws.conv);
  if (s_.obs.proprio_dim > 0) ws.sum += state_.forward(proprio, ws.state);
  return fuse_.forward(ws.sum, ws.fuse);
}

template <class T>
void TdmpcModel<T>::encode_backward(const nn::Mat<T>& dz, EncodeWs& ws) {
  if (!s_.pixels()) {
    state_.backward(dz, ws.state, false);
    return;
  }
  ws.dsum = *fuse_.backward(dz, ws.fuse, true);
  if (s_.obs.proprio_dim > 0) state_.backward(ws.dsum, ws.state, false);
  conv_.backward(ws.dsum, ws.conv, false);
}

// ---- bytes (the learner -> actor model transfer)

namespace {

constexpr uint32_t kModelMagic = 0x4d544e4cu;  // "LNTM"

// Bounds that keep a forged spec from asking for gigabytes of scratch at act() time: the widest
// conv layer's buffers (its output, or its 3x3 patches) per observation, in floats.
constexpr int64_t kMaxConvBuffer = int64_t(1) << 26;


[[noreturn]] void bad_spec(const std::string& what) { throw nn::FormatError("tdmpc model: bad spec: " + what); }

void check_spec(const TdmpcSpec& t) {
  const PolicySpec& s = t.obs;
  auto in = [](int64_t v, int64_t lo, int64_t hi) { return v >= lo && v <= hi; };
  if (!in(s.n_cameras, 0, 8)) bad_spec("n_cameras " + std::to_string(s.n_cameras) + " not in [0, 8]");
  if (s.pixels() && (!in(s.height, 3, 1024) || !in(s.width, 3, 1024)))
    bad_spec("image " + std::to_string(s.height) + "x" + std::to_string(s.width) + " not in [3, 1024]^2");
  if (!in(s.proprio_dim, 0, 4096)) bad_spec("proprio_dim " + std::to_string(s.proprio_dim) + " not in [0, 4096]");
  if (!in(s.action_dim, 1, 64)) bad_spec("action_dim " + std::to_string(s.action_dim) + " not in [1, 64]");
  if (!in(s.filters, 1, 1024)) bad_spec("filters " + std::to_string(s.filters) + " not in [1, 1024]");
  for (int32_t st : s.strides)
    if (!in(st, 1, 4)) bad_spec("stride " + std::to_string(st) + " not in [1, 4]");
  // Not used by the TOLD model, but part of the spec (it round-trips whole): bounded all the same.
  if (!in(s.feature_dim, 1, 4096) || !in(s.hidden, 1, 16384) || !in(s.hidden_layers, 0, 16))
    bad_spec("feature_dim, hidden or hidden_layers out of range");
  for (float f : {s.log_std_min, s.log_std_max, s.pixel_scale, s.pixel_offset})
    if (!std::isfinite(f)) bad_spec("a non-finite float field");
  if (!in(t.latent_dim, 1, 4096)) bad_spec("latent_dim " + std::to_string(t.latent_dim) + " not in [1, 4096]");
  if (!in(t.enc_dim, 1, 16384) || !in(t.mlp_dim, 1, 16384)) bad_spec("enc_dim or mlp_dim not in [1, 16384]");
  if (!s.pixels() && s.proprio_dim < 1) bad_spec("no cameras and no proprio");
  if (tdmpc_param_count(t) < 1) bad_spec("image too small for the convs");
}

}  // namespace

int64_t tdmpc_param_count(const TdmpcSpec& t) {
  const PolicySpec& s = t.obs;
  const int64_t L = t.latent_dim, A = s.action_dim, M = t.mlp_dim, E = t.enc_dim, P = s.proprio_dim;
  auto lin = [](int64_t in, int64_t out) { return in * out + out; };
  int64_t n = 0;
  if (s.pixels()) {
    int64_t h = s.height, w = s.width, c = s.image_channels();
    for (int32_t st : s.strides) {
      if (h < 3 || w < 3 || st < 1) return 0;
      h = (h - 3) / st + 1, w = (w - 3) / st + 1;
      n += lin(9 * c, s.filters) + 2 * int64_t(s.filters);  // conv, LayerNorm over channels
      c = s.filters;
    }
    n += lin(h * w * c, L) + lin(L, E) + lin(E, L);  // flatten -> latent, fuse
  }
  if (P > 0) n += lin(P, E) + lin(E, L);
  n += lin(L + A, M) + lin(M, M) + lin(M, L);                  // dynamics
  n += lin(L + A, M) + lin(M, M) + lin(M, 1);                  // reward
  n += 2 * (lin(L + A, M) + 2 * M + lin(M, M) + lin(M, 1));    // Q1, Q2
  n += lin(L, M) + lin(M, M) + lin(M, A);                      // pi
  return n;
}

bool is_tdmpc_model(const std::vector<uint8_t>& b) {
  uint32_t m = 0;
  if (b.size() < sizeof m) return false;
  std::memcpy(&m, b.data(), sizeof m);
  return m == kModelMagic;
}

std::vector<uint8_t> encode_tdmpc_model(const TdmpcSpec& t, TdmpcModel<float>& m) {
  if (!(t == m.spec())) throw std::invalid_argument("encode_tdmpc_model: the spec is not the model's");
  const PolicySpec& s = t.obs;
  std::vector<uint8_t> out;
  put_pod(out, kModelMagic);
  put_pod(out, kTdmpcModelFormatVersion);
  write_policy_spec(out, s);
  for (int32_t v : {t.latent_dim, t.enc_dim, t.mlp_dim}) put_pod(out, v);
  const std::vector<uint8_t> params = nn::serialize_params(m.params());
  put_pod(out, uint64_t(params.size()));
  out.insert(out.end(), params.begin(), params.end());
  return out;
}

TdmpcModel<float> decode_tdmpc_model(const uint8_t* data, size_t size) {
  ByteReader r{data, size, "tdmpc model"};
  if (r.get<uint32_t>() != kModelMagic) throw nn::FormatError("tdmpc model: bad magic (not an LNTM payload)");
  const uint32_t version = r.get<uint32_t>();
  if (version != kTdmpcModelFormatVersion)
    throw nn::FormatError("tdmpc model: format version " + std::to_string(version) + ", this build reads " +
                          std::to_string(kTdmpcModelFormatVersion));
  TdmpcSpec t;
  t.obs = read_policy_spec(r);
  const PolicySpec& s = t.obs;
  for (int32_t* v : {&t.latent_dim, &t.enc_dim, &t.mlp_dim}) *v = r.get<int32_t>();
  check_spec(t);
  if (s.pixels()) {  // the widest conv's output and patch buffers, per observation
    int64_t h = s.height, w = s.width, c = s.image_channels();
    for (int32_t st : s.strides) {
      h = (h - 3) / st + 1, w = (w - 3) / st + 1;
      if (h * w * std::max<int64_t>(s.filters, 9 * c) > kMaxConvBuffer) bad_spec("conv buffers too large");
      c = s.filters;
    }
    if (s.strides.empty() && int64_t(s.height) * s.width * c > kMaxConvBuffer) bad_spec("image too large");
  }
  const uint64_t n = r.get<uint64_t>();
  if (n != size - r.at)
    throw nn::FormatError("tdmpc model: parameter blob of " + std::to_string(n) + " bytes, " +
                          std::to_string(size - r.at) + " present");
  // Every float takes 4 bytes of the blob: a spec whose parameters cannot be in the bytes that
  // came with it is refused before the model is built (so before anything is allocated for it).
  const int64_t count = tdmpc_param_count(t);
  if (uint64_t(count) > n / 4)
    throw nn::FormatError("tdmpc model: the spec needs " + std::to_string(count) + " floats, the blob has " +
                          std::to_string(n) + " bytes");
  TdmpcModel<float> m(t);
  nn::deserialize_params(data + r.at, size_t(n), m.params());
  return m;
}

// ---- planning adapter

void TdmpcPlanningModel::step(const nn::Matf& z, const nn::Matf& a, nn::Matf& z_next, nn::Matf& reward) {
  nn::concat_features<float>(z, a, za_);
  z_next = m_.dynamics().forward(za_, ws_d_);
  reward = m_.reward().forward(za_, ws_r_);
}

void TdmpcPlanningModel::terminal_value(const nn::Matf& z, nn::Matf& value) {
  policy(z, value_std_, value_rng_, a_);
  nn::concat_features<float>(z, a_, za_);
  value = m_.q1().forward(za_, ws_q1_).cwiseMin(m_.q2().forward(za_, ws_q2_));
}

bool TdmpcPlanningModel::policy(const nn::Matf& z, float std, std::mt19937& rng, nn::Matf& action) {
  const nn::Matf& out = m_.pi().forward(z, ws_pi_);
  eps_.resize(out.rows(), out.cols());
  if (std > 0) {
    std::normal_distribution<float> n(0.f, 1.f);
    for (Eigen::Index i = 0; i < eps_.size(); ++i) eps_.data()[i] = n(rng);
  }
  pi_action<float>(out, std, eps_, action);
  return true;
}

template void pi_action<float>(const nn::Matf&, float, const nn::Matf&, nn::Matf&, float);
template void pi_action<double>(const nn::Matd&, double, const nn::Matd&, nn::Matd&, double);
template void pi_action_backward<float>(const nn::Matf&, const nn::Matf&, nn::Matf&);
template void pi_action_backward<double>(const nn::Matd&, const nn::Matd&, nn::Matd&);
template class TdmpcModel<float>;
template class TdmpcModel<double>;

}  // namespace lane
