// TD-MPC's task-oriented latent dynamics model (TOLD; MoDem appendix B, Eq. 5), as MoDem's
// published code builds it, on lane::nn and templated on the scalar (float for use, double for
// gradient checks):
//   representation  z = h(s):  from pixels, fuse(conv(o) + state(proprio)); from state, state(s)
//                   (conv: the learner's encoder family, ReLU(LayerNorm(conv 3x3)) per stride,
//                   flatten, Linear -> latent; state and fuse: Linear, ELU, Linear)
//   dynamics        z' = d([z; a]), reward r = R([z; a]): Linear, ELU, Linear, ELU, Linear
//   value           Q_i([z; a]) = Linear, LayerNorm, Tanh, Linear, ELU, Linear   (i = 1, 2)
//   policy          pi(z) = tanh(Linear, ELU, Linear, ELU, Linear), optionally plus clipped noise
// Initialisation as TD-MPC: orthogonal weights (gain sqrt(2) for convs), zero biases, and the last
// layers of R, Q1 and Q2 zero. A model owns its nets; forward passes are const (their scratch is
// the caller's workspace), backward passes accumulate gradients; not thread-safe for backward.
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "core/policy/mppi.h"
#include "core/nn/sequential.h"
#include "core/policy/policy.h"

namespace lane {

struct TdmpcSpec {
  PolicySpec obs;          // cameras, image size, proprio_dim, action_dim, filters, strides
  int32_t latent_dim = 50; // MoDem: 50
  int32_t enc_dim = 256;   // hidden width of the state encoder and the fuse MLP (MoDem: 256)
  int32_t mlp_dim = 512;   // hidden width of d, R, Q, pi (MoDem: 512)
  bool pixels() const { return obs.pixels(); }
  int action_dim() const { return obs.action_dim; }
  bool operator==(const TdmpcSpec& o) const {
    return obs == o.obs && latent_dim == o.latent_dim && enc_dim == o.enc_dim && mlp_dim == o.mlp_dim;
  }
};

// pi's action from its raw output: a = tanh(out) when std == 0 (TD-MPC's pi(z)), else
// clamp(tanh(out) + clamp(std * eps, -clip, clip), -1 + 1e-6, 1 - 1e-6) (TD-MPC's truncated normal
// sample); eps (A, B) standard normal, unused when std == 0. The clamp is straight-through (as
// TD-MPC's), so da/dout = 1 - tanh(out)^2 in both cases.
template <class T>
void pi_action(const nn::Mat<T>& out, T std, const nn::Mat<T>& eps, nn::Mat<T>& action, T clip = T(0.3));
template <class T>
void pi_action_backward(const nn::Mat<T>& out, const nn::Mat<T>& daction, nn::Mat<T>& dout);

template <class T>
class TdmpcModel {
 public:
  using Net = nn::Sequential<T>;
  struct EncodeWs {
    typename Net::Workspace conv, state, fuse;
    nn::Mat<T> sum, dsum;
  };

  // Throws nn::ShapeError on an impossible spec (images too small for the convs, sizes < 1).
  TdmpcModel(const TdmpcSpec& s, const std::string& prefix = "");
  TdmpcModel(TdmpcModel&&) = default;
  void init(std::mt19937& rng);
  const TdmpcSpec& spec() const { return s_; }

  // z = h(s) (latent, B), owned by ws. pixels: (H W C, B) scaled images (ignored from state);
  // proprio: (proprio_dim, B).
  const nn::Mat<T>& encode(const nn::Mat<T>& pixels, const nn::Mat<T>& proprio, EncodeWs& ws) const;
  // From dL/dz of the pass recorded in ws: accumulates the encoder's parameter gradients.
  void encode_backward(const nn::Mat<T>& dz, EncodeWs& ws);

  Net& dynamics() { return d_; }
  Net& reward() { return r_; }
  Net& q1() { return q1_; }
  Net& q2() { return q2_; }
  Net& pi() { return pi_; }
  const Net& dynamics() const { return d_; }
  const Net& reward() const { return r_; }
  const Net& q1() const { return q1_; }
  const Net& q2() const { return q2_; }
  const Net& pi() const { return pi_; }

  nn::ParamList<T> encoder_params();
  nn::ParamList<T> q_params() { return nn::join(q1_.params(), q2_.params()); }
  nn::ParamList<T> pi_params() { return pi_.params(); }
  // Every tensor: encoder, dynamics, reward, Q1, Q2, pi (a fixed order: checkpoints, EMA, transfer).
  nn::ParamList<T> params();

 private:
  TdmpcSpec s_;
  Net conv_, state_, fuse_, d_, r_, q1_, q2_, pi_;
};

// A float model as the planner sees it (MoDem appendix B, "Planning"): step = d and R on [z; a],
// terminal value = min(Q1, Q2)(z, pi(z, value_std)), policy = pi(z, std). Borrows the model.
class TdmpcPlanningModel : public PlanningModel {
 public:
  explicit TdmpcPlanningModel(const TdmpcModel<float>& m, float value_std = 0.05f) : m_(m), value_std_(value_std) {}
  int action_dim() const override { return m_.spec().action_dim(); }
  void step(const nn::Matf& z, const nn::Matf& a, nn::Matf& z_next, nn::Matf& reward) override;
  void terminal_value(const nn::Matf& z, nn::Matf& value) override;
  bool policy(const nn::Matf& z, float std, std::mt19937& rng, nn::Matf& action) override;
  void set_value_std(float s) { value_std_ = s; }

 private:
  const TdmpcModel<float>& m_;
  float value_std_;
  std::mt19937 value_rng_{7};
  nn::Matf za_, eps_, a_;
  nn::Sequential<float>::Workspace ws_d_, ws_r_, ws_q1_, ws_q2_, ws_pi_;
};

// The online model as bytes (what the learner publishes to planning actors; not the EMA target).
// Layout (little-endian): "LNTM" | u32 version (=1) | every TdmpcSpec field: i32 n_cameras,
// height, width, proprio_dim, action_dim, filters, feature_dim, hidden, hidden_layers, n_strides,
// n_strides x i32 stride, f32 log_std_min, log_std_max, pixel_scale, pixel_offset, i32 latent_dim,
// enc_dim, mlp_dim | u64 n | n bytes of nn::serialize_params(model.params()) (a model built with
// the default prefix ""). Throws std::invalid_argument when spec != model.spec().
constexpr uint32_t kTdmpcModelFormatVersion = 1;
std::vector<uint8_t> encode_tdmpc_model(const TdmpcSpec& spec, TdmpcModel<float>& model);
// Builds the model from the spec in the bytes and loads its parameters. Hostile bytes are
// expected: every length and field is bounded (image side <= 1024, widths <= 16384, ...) and the
// spec's parameter count must fit in the bytes that came with it before anything is allocated, so
// a forged spec cannot allocate more than the message's own size. Throws nn::FormatError (one
// line) on anything inconsistent; nothing half-loaded is returned.
TdmpcModel<float> decode_tdmpc_model(const uint8_t* data, size_t size);
inline TdmpcModel<float> decode_tdmpc_model(const std::vector<uint8_t>& b) { return decode_tdmpc_model(b.data(), b.size()); }
// True when the bytes start with LNTM's magic (a TD-MPC model, not a policy): what a receiver
// of LANE_POLICY payloads decodes them as. Says nothing about the rest of the bytes.
bool is_tdmpc_model(const std::vector<uint8_t>& b);
// The number of floats in a TdmpcModel of this spec (0 when the spec's convs do not fit the image).
int64_t tdmpc_param_count(const TdmpcSpec& s);

extern template class TdmpcModel<float>;
extern template class TdmpcModel<double>;

}  // namespace lane
