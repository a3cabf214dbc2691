#include "learner/tdmpc_agent.h"

#include <cmath>
#include <cstring>

#include "core/nn/augment.h"
#include "core/nn/optim.h"
#include "core/nn/serialize.h"
#include "learner/state_blocks.h"

namespace lane::learner {

namespace {

constexpr uint32_t kStateMagic = 0x44544e4cu;  // "LNTD"
constexpr uint32_t kStateVersion = 1;

void check_finite(float v, const char* what, int64_t update, const char* state) {
  if (!std::isfinite(v))
    throw DivergedError(std::string("non-finite ") + what + " at TD-MPC update " + std::to_string(update) +
                        "; updates stopped, " + state);
}

Adam::Options adam_options(const TdmpcConfig& c) {
  Adam::Options o{c.lr};
  o.clip_norm = c.grad_clip;
  return o;
}

}  // namespace

TdmpcAgent::TdmpcAgent(const TdmpcConfig& c)
    : c_(c), rng_(uint32_t(c.seed)), m_(c.spec), target_(c.spec, "target.") {
  if (c.horizon < 1 || c.batch_size < 1 || c.update_freq < 1)
    throw std::invalid_argument("tdmpc: horizon, batch_size and update_freq must be >= 1");
  m_.init(rng_);
  nn::copy_params(target_.params(), m_.params());
  opt_ = std::make_unique<Adam>(m_.params(), adam_options(c));
  pi_opt_ = std::make_unique<Adam>(m_.pi_params(), adam_options(c));
  bc_opt_ = std::make_unique<Adam>(m_.params(), adam_options(c));
}

void TdmpcAgent::fill_normal(nn::Matf& m, Eigen::Index rows, Eigen::Index cols) {
  m.resize(rows, cols);
  std::normal_distribution<float> n(0.f, 1.f);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = n(rng_);
}

// Random shift (fresh per image) of n stacked HWC images, then scaled to a pixel batch.
void TdmpcAgent::augment_to_pixels(const std::vector<uint8_t>& in, int n, nn::Matf& pixels) {
  const PolicySpec& s = c_.spec.obs;
  const std::vector<uint8_t>* src = &in;
  if (c_.augment && c_.aug_pad > 0) {
    aug_.resize(in.size());
    nn::random_shift(in.data(), aug_.data(), n, s.height, s.width, s.image_channels(), c_.aug_pad, rng_);
    src = &aug_;
  }
  nn::images_to_batch(src->data(), n, s.image_bytes(), s.pixel_scale, s.pixel_offset, pixels);
}

TdmpcUpdateInfo TdmpcAgent::update(const SeqBatch& b) {
  const TdmpcSpec& s = c_.spec;
  const int n = b.size, H = b.horizon();
  const bool px = s.pixels();
  const int A = s.action_dim(), P = s.obs.proprio_dim;
  bool ok = H >= 1 && n >= 1 && b.obs.size() == size_t(px ? H + 1 : 0) && b.proprio.size() == size_t(H + 1) &&
            b.reward.size() == size_t(H) && b.not_done.size() == size_t(H) && b.weight.rows() == 1 &&
            b.weight.cols() == n;
  for (size_t t = 0; ok && t < b.obs.size(); ++t) ok = b.obs[t].size() == size_t(n) * size_t(s.obs.image_bytes());
  for (size_t t = 0; ok && t < b.proprio.size(); ++t) ok = b.proprio[t].rows() == P && b.proprio[t].cols() == n;
  for (size_t t = 0; ok && t < size_t(H); ++t)
    ok = b.action[t].rows() == A && b.action[t].cols() == n && b.reward[t].rows() == 1 && b.reward[t].cols() == n &&
         b.not_done[t].rows() == 1 && b.not_done[t].cols() == n;
  if (!ok) throw std::invalid_argument("tdmpc update: inconsistent sequence batch");

  // --- targets from s_1..s_H, all H n observations in one pass (no gradient): the EMA encoder's
  // latents for the consistency loss and y_t = r_t + gamma (1 - terminal_t) min Qbar(z', pi(z')).
  if (px) {
    stacked_.resize(size_t(H) * size_t(n) * size_t(s.obs.image_bytes()));
    for (int t = 0; t < H; ++t)
      std::memcpy(stacked_.data() + size_t(t) * b.obs[size_t(t + 1)].size(), b.obs[size_t(t + 1)].data(),
                  b.obs[size_t(t + 1)].size());
    augment_to_pixels(stacked_, H * n, px_next_);
  }
  pr_next_.resize(P, H * n);
  for (int t = 0; t < H; ++t) pr_next_.middleCols(t * n, n) = b.proprio[size_t(t + 1)];
  const nn::Matf& z_next = m_.encode(px_next_, pr_next_, enc_ws_);
  const nn::Matf& zbar = target_.encode(px_next_, pr_next_, enc_t_ws_);
  fill_normal(eps_, A, H * n);
  pi_action<float>(m_.pi().forward(z_next, ws_pi_), c_.min_std, eps_, a_next_);
  nn::concat_features<float>(z_next, a_next_, za_);
  q_ = target_.q1().forward(za_, ws_q1_).cwiseMin(target_.q2().forward(za_, ws_q2_));
  SeqTerms<float>& terms = ws_.terms;
  terms.y.resize(size_t(H)), terms.r.resize(size_t(H)), terms.z_target.resize(size_t(H));
  for (int t = 0; t < H; ++t) {
    terms.r[size_t(t)] = b.reward[size_t(t)];
    terms.y[size_t(t)] = b.reward[size_t(t)] + c_.gamma * b.not_done[size_t(t)].cwiseProduct(q_.middleCols(t * n, n));
    terms.z_target[size_t(t)] = zbar.middleCols(t * n, n);
  }

  // --- model loss on the rollout from h(aug(s_0)), backward through time, one clipped step.
  if (px) augment_to_pixels(b.obs[0], n, in_.pixels0);
  in_.proprio0 = b.proprio[0];
  in_.action = b.action;
  const SeqLoss<float> sl = model_loss(m_, in_, b.weight, c_.coefs, ws_);
  TdmpcUpdateInfo info;
  info.loss = sl.loss;
  info.consistency = sl.consistency, info.reward = sl.reward, info.value = sl.value;
  if (!std::isfinite(sl.loss)) {
    opt_->zero_grad();
    check_finite(sl.loss, "model loss", updates_, "weights unchanged");
  }
  info.grad_norm = nn::grad_norm(m_.params());
  opt_->step(true);  // gradients cleared in the same pass
  info.priority.assign(sl.priority.data(), sl.priority.data() + sl.priority.size());

  // --- policy: -sum_t rho^t min Q(z_t, pi(z_t)) on the rollout's detached latents (t = 0..H),
  // scored by the critics this update just stepped (as the published code).
  zs_ = ws_.z;
  pi_eps_.resize(zs_.size());
  for (auto& e : pi_eps_) fill_normal(e, A, n);
  info.pi_loss = policy_loss<float>(m_, zs_, pi_eps_, c_.min_std, c_.coefs.rho);
  if (!std::isfinite(info.pi_loss)) {
    pi_opt_->zero_grad();
    check_finite(info.pi_loss, "policy loss", updates_, "this update's model step was applied; pi and EMA unchanged");
  }
  pi_opt_->step(true);

  ++updates_;
  if (updates_ % c_.update_freq == 0) nn::polyak_update(target_.params(), m_.params(), c_.tau);
  return info;
}

float TdmpcAgent::bc_update(const SeqBatch& b) {
  const TdmpcSpec& s = c_.spec;
  const int n = b.size, A = s.action_dim();
  if (n < 1 || b.horizon() < 1 || b.proprio.empty() || b.proprio[0].rows() != s.obs.proprio_dim ||
      b.proprio[0].cols() != n || b.action[0].rows() != A || b.action[0].cols() != n ||
      (s.pixels() && (b.obs.empty() || b.obs[0].size() != size_t(n) * size_t(s.obs.image_bytes()))))
    throw std::invalid_argument("tdmpc bc_update: needs the first observation and action of every sequence");
  if (s.pixels()) augment_to_pixels(b.obs[0], n, in_.pixels0);
  const nn::Matf& z = m_.encode(in_.pixels0, b.proprio[0], enc_ws_);
  const nn::Matf out = m_.pi().forward(z, ws_pi_);
  const nn::Matf a = out.array().tanh().matrix();
  // L = mean over all A n entries of (tanh(out) - a)^2 (MoDem's init_bc, reduce = mean).
  const nn::Matf err = a - b.action[0];
  const float loss = err.squaredNorm() / float(A * n);
  if (!std::isfinite(loss)) check_finite(loss, "BC loss", bc_updates_, "weights unchanged");
  nn::Matf dout;
  pi_action_backward<float>(out, ((2.f / float(A * n)) * err.array()).matrix(), dout);
  const nn::Matf dz = *m_.pi().backward(dout, ws_pi_, true);
  m_.encode_backward(dz, enc_ws_);
  bc_opt_->step(true);
  ++bc_updates_;
  nn::copy_params(target_.params(), m_.params());  // the EMA starts from the pretrained model
  return loss;
}

void TdmpcAgent::encode(const uint8_t* images, const float* proprio, nn::Matf& z) {
  const PolicySpec& s = c_.spec.obs;
  nn::Matf pr = Eigen::Map<const nn::Matf>(proprio, s.proprio_dim, 1);
  nn::Matf pixels;
  if (s.pixels()) {
    stacked_.resize(size_t(s.image_bytes()));
    stack_cameras(images, s.n_cameras, s.height, s.width, stacked_.data());
    nn::images_to_batch(stacked_.data(), 1, s.image_bytes(), s.pixel_scale, s.pixel_offset, pixels);
  }
  z = m_.encode(pixels, pr, act_ws_);
}

std::vector<uint8_t> TdmpcAgent::save_state() {
  AgentState st;
  st.params = nn::serialize_params(all_params());
  for (auto* o : {opt_.get(), pi_opt_.get(), bc_opt_.get()}) st.adams.push_back(save_adam(*o));
  st.updates = updates_, st.bc_updates = bc_updates_, st.rng = rng_;
  return encode_agent_state(kStateMagic, kStateVersion, st);
}

void TdmpcAgent::load_state(const std::vector<uint8_t>& in) {
  const AgentState st = decode_agent_state(in, kStateMagic, kStateVersion, 3, "tdmpc learner state");
  TdmpcAgent check(c_);  // validate on a scratch agent first: this one stays intact on error
  for (TdmpcAgent* a : {&check, this}) {
    nn::deserialize_params(st.params, a->all_params());
    load_adam(*a->opt_, st.adams[0]);
    load_adam(*a->pi_opt_, st.adams[1]);
    load_adam(*a->bc_opt_, st.adams[2]);
  }
  updates_ = st.updates, bc_updates_ = st.bc_updates, rng_ = st.rng;
}

}  // namespace lane::learner
