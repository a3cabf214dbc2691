#include "learner/sac_agent.h"

#include <cmath>
#include <cstring>

#include "core/nn/augment.h"
#include "core/nn/optim.h"
#include "core/nn/serialize.h"
#include "learner/sac_losses.h"
#include "learner/state_blocks.h"

namespace lane::learner {

namespace {

nn::Sequential<float> make_critic(const SacConfig& c, const std::string& name) {
  // Q(h, a): [feature; proprio; action] -> hidden x L -> 1 (paper 7.10), optionally with
  // LayerNorm before each hidden activation.
  const PolicySpec& s = c.spec;
  return nn::make_mlp<float>(name, s.head_input() + s.action_dim,
                             std::vector<int>(size_t(s.hidden_layers), s.hidden), 1, nn::Act::kRelu,
                             c.critic_layernorm);
}

void check_finite(float v, const char* what, int64_t update, const char* state = "weights unchanged") {
  if (!std::isfinite(v))
    throw DivergedError(std::string("non-finite ") + what + " at update " + std::to_string(update) +
                        "; updates stopped, " + state);
}

// [a; b] into out without reallocating when the shape is unchanged.
void stack_rows(const nn::Matf& a, const nn::Matf& b, nn::Matf& out) {
  out.resize(a.rows() + b.rows(), a.cols());
  out.topRows(a.rows()) = a;
  out.bottomRows(b.rows()) = b;
}

constexpr uint32_t kStateMagic = 0x4b434e4cu;  // "LNCK"
constexpr uint32_t kStateVersion = 1;

}  // namespace

SacAgent::SacAgent(const SacConfig& c)
    : c_(c),
      rng_(uint32_t(c.seed)),
      enc_(make_policy_encoder(c.spec, "encoder")),
      enc_t_(make_policy_encoder(c.spec, "encoder_target")),
      q1_(make_critic(c, "q1")),
      q2_(make_critic(c, "q2")),
      q1_t_(make_critic(c, "q1_target")),
      q2_t_(make_critic(c, "q2_target")),
      actor_(make_policy_actor(c.spec, "actor")),
      log_alpha_("log_alpha", 1, 1),
      head_(c.spec.action_dim, c.spec.log_std_min, c.spec.log_std_max) {
  enc_.init(rng_);
  q1_.init(rng_);
  q2_.init(rng_);
  actor_.init(rng_);
  if (c.spec.pixels()) nn::copy_params(enc_t_.params(), enc_.params());
  nn::copy_params(q1_t_.params(), q1_.params());
  nn::copy_params(q2_t_.params(), q2_.params());
  log_alpha_.value(0, 0) = std::log(c.init_temperature);
  critic_opt_ = std::make_unique<Adam>(nn::join(enc_.params(), nn::join(q1_.params(), q2_.params())),
                                       Adam::Options{c.critic_lr});
  actor_opt_ = std::make_unique<Adam>(actor_.params(), Adam::Options{c.actor_lr});
  Adam::Options ao{c.alpha_lr};
  ao.beta1 = c.alpha_beta1;
  alpha_opt_ = std::make_unique<Adam>(nn::ParamList<float>{&log_alpha_}, ao);
  bc_opt_ = std::make_unique<Adam>(nn::join(enc_.params(), actor_.params()), Adam::Options{c.bc_lr});
}

float SacAgent::temperature() const { return std::exp(log_alpha_.value(0, 0)); }

nn::ParamList<float> SacAgent::all_params() {
  nn::ParamList<float> ps = nn::join(enc_.params(), enc_t_.params());
  for (auto* net : {&q1_, &q2_, &q1_t_, &q2_t_, &actor_}) ps = nn::join(ps, net->params());
  ps.push_back(&log_alpha_);
  return ps;
}

void SacAgent::augment(const std::vector<uint8_t>& in, int n, std::vector<uint8_t>& out) {
  const PolicySpec& s = c_.spec;
  out.resize(in.size());
  if (c_.augment && c_.aug_pad > 0)
    nn::random_shift(in.data(), out.data(), n, s.height, s.width, s.image_channels(), c_.aug_pad, rng_);
  else
    out = in;
}

void SacAgent::encode(const nn::Sequential<float>& enc, const std::vector<uint8_t>& images, const nn::Matf& proprio,
                      int n, nn::Matf& pixels, nn::Sequential<float>::Workspace& ws, nn::Matf& head_in) {
  const PolicySpec& s = c_.spec;
  if (!s.pixels()) {
    head_in = proprio;
    return;
  }
  nn::images_to_batch(images.data(), n, s.image_bytes(), s.pixel_scale, s.pixel_offset, pixels);
  const nn::Matf& h = enc.forward(pixels, ws);
  stack_rows(h, proprio, head_in);
}

UpdateInfo SacAgent::update(const TrainBatch& b) {
  const PolicySpec& s = c_.spec;
  const int n = b.size;
  const float inv_n = 1.f / float(n);
  const float alpha = temperature();
  UpdateInfo info;
  info.temperature = alpha;

  // --- inputs: augmented o and o' (DrQ), encoded by the online encoder (with grad for o) and,
  // with learner.target_encoder, o' again by the target encoder for the target critics.
  if (s.pixels()) {
    augment(b.obs, n, aug_o_);
    augment(b.next_obs, n, aug_o2_);
  }
  encode(enc_, aug_o_, b.proprio, n, px_o_, ws_enc_, h_);
  encode(enc_, aug_o2_, b.next_proprio, n, px_o2_, ws_enc2_, h2_);     // actor's view of o' (no grad)
  const bool target_enc = s.pixels() && c_.target_encoder;
  if (target_enc)  // target critics' view of o': the same scaled pixels through the target encoder
    stack_rows(enc_t_.forward(px_o2_, ws_enc2t_), b.next_proprio, h2t_);
  const nn::Matf& h2t = target_enc ? h2t_ : h2_;  // from state, h2_ is next_proprio

  // --- TD target: y = r_dense + gamma (1 - terminal) (min(Q1', Q2')(o', a') - T log pi(a'|o')),
  // a' ~ pi(.|o'); clipped to [r_live/(1-gamma), r_done] (paper 4.4). Truncated ends bootstrap.
  const nn::Matf& out2 = actor_.forward(h2_, ws_pi2_);
  head_.sample(out2, rng_, a2_, logp2_, tg2_);
  stack_rows(h2t, a2_, qin_t_);
  const nn::Matf& qt1 = q1_t_.forward(qin_t_, ws_q1t_);
  const nn::Matf& qt2 = q2_t_.forward(qin_t_, ws_q2t_);
  y_.resize(1, n);
  int clipped = 0;
  const ValueClip clip{c_.value_clip, c_.q_low(), c_.q_high()};
  for (int i = 0; i < n; ++i) {
    bool c = false;
    y_(0, i) = td_target(b.reward(0, i), b.not_done(0, i), qt1(0, i), qt2(0, i), logp2_(0, i), alpha, c_.gamma, clip, &c);
    clipped += c;
  }
  info.clipped_fraction = float(clipped) * inv_n;
  info.target_mean = y_.mean();

  // --- critic loss: sum_i mean_b w_b (Q_i(h, a) - y)^2.
  stack_rows(h_, b.action, qin_);
  const nn::Matf& q1 = q1_.forward(qin_, ws_q1_);
  const nn::Matf& q2 = q2_.forward(qin_, ws_q2_);
  const nn::Matf e1 = q1 - y_, e2 = q2 - y_;
  info.critic_loss = (b.weight.array() * (e1.array().square() + e2.array().square())).sum() * inv_n;
  info.q1_mean = q1.mean();
  info.q2_mean = q2.mean();
  check_finite(info.critic_loss, "critic loss", updates_);
  info.td_error.resize(size_t(n));
  for (int i = 0; i < n; ++i) info.td_error[size_t(i)] = 0.5f * (std::abs(e1(0, i)) + std::abs(e2(0, i)));

  // Actor step preparation happens before any parameter changes, so a NaN there also leaves
  // the weights untouched.
  const bool actor_step = (updates_ + 1) % c_.actor_every == 0;
  if (actor_step) {
    // pi on the critic encoder's detached features h (computed before this critic step).
    const nn::Matf& out = actor_.forward(h_, ws_pi_);
    head_.sample(out, rng_, a_, logp_, tg_);
    info.entropy = -logp_.mean();
    check_finite(info.entropy, "policy log-prob", updates_);
  }

  // --- critic backward (encoder gets the sum of both critics' feature gradients) and step.
  dq_ = (2.f * inv_n) * (b.weight.array() * e1.array()).matrix();
  const nn::Matf* dx1 = q1_.backward(dq_, ws_q1_, s.pixels());
  if (s.pixels()) dh_ = dx1->topRows(s.feature_dim);
  dq_ = (2.f * inv_n) * (b.weight.array() * e2.array()).matrix();
  const nn::Matf* dx2 = q2_.backward(dq_, ws_q2_, s.pixels());
  if (s.pixels()) {
    dh_ += dx2->topRows(s.feature_dim);
    enc_.backward(dh_, ws_enc_, false);
  }
  critic_opt_->step(true);  // gradients cleared in the same pass

  if (actor_step) {
    // --- actor loss: mean(T log pi(a|h) - min(Q1, Q2)(h, a)), a = tanh sample (SAC Eq. 7/9).
    stack_rows(h_, a_, qin_pi_);
    const nn::Matf& qp1 = q1_.forward(qin_pi_, ws_q1pi_);
    const nn::Matf& qp2 = q2_.forward(qin_pi_, ws_q2pi_);
    nn::Matf d1, d2;
    info.actor_loss = actor_loss(qp1, qp2, logp_, alpha, d1, d2);
    check_finite(info.actor_loss, "actor loss", updates_, "this update's critic step was applied; actor, temperature "
                 "and targets unchanged");
    const int off = s.head_input();
    da_ = q1_.backward(d1, ws_q1pi_, true)->middleRows(off, s.action_dim);
    da_ += q2_.backward(d2, ws_q2pi_, true)->middleRows(off, s.action_dim);
    critic_opt_->zero_grad();  // the actor loss must not move the critics
    dlogp_ = nn::Matf::Constant(1, n, alpha * inv_n);
    head_.backward(da_, dlogp_, tg_, dout_);
    actor_.backward(dout_, ws_pi_, false);
    actor_opt_->step(true);  // gradients cleared in the same pass
    // --- temperature: loss = mean(T (-log pi - target_entropy)) (DrQ); d/dlog T = T * mean(...).
    info.alpha_loss = temperature_loss(alpha, info.entropy, c_.entropy_target());
    log_alpha_.grad(0, 0) = info.alpha_loss;  // d/dlog T of T (H - H_target) is the loss itself
    alpha_opt_->step(true);  // gradients cleared in the same pass
    info.actor_updated = true;
  }

  ++updates_;
  if (updates_ % c_.target_every == 0) {
    nn::polyak_update(q1_t_.params(), q1_.params(), c_.critic_tau);
    nn::polyak_update(q2_t_.params(), q2_.params(), c_.critic_tau);
    if (target_enc) nn::polyak_update(enc_t_.params(), enc_.params(), c_.encoder_tau);
  }
  return info;
}

float SacAgent::bc_update(const TrainBatch& b) {
  const PolicySpec& s = c_.spec;
  const int n = b.size;
  if (s.pixels()) augment(b.obs, n, aug_o_);
  encode(enc_, aug_o_, b.proprio, n, px_o_, ws_enc_, h_);
  const nn::Matf& out = actor_.forward(h_, ws_pi_);
  head_.mean(out, a_);
  // L = mean over tuples of ||tanh(mu) - a||^2; dL/dmu = 2 (tanh(mu) - a)(1 - tanh(mu)^2) / n.
  const nn::Matf err = a_ - b.action;
  const float loss = err.squaredNorm() / float(n);
  check_finite(loss, "BC loss", bc_updates_);
  dout_ = nn::Matf::Zero(out.rows(), n);
  dout_.topRows(s.action_dim) = ((2.f / float(n)) * err.array() * (1.f - a_.array().square())).matrix();
  const nn::Matf* dh = actor_.backward(dout_, ws_pi_, s.pixels());
  if (s.pixels()) {
    dh_ = dh->topRows(s.feature_dim);
    enc_.backward(dh_, ws_enc_, false);
  }
  bc_opt_->step(true);  // gradients cleared in the same pass
  ++bc_updates_;
  // The target encoder starts from the pretrained encoder (MoDem pretrains before RL).
  if (s.pixels()) nn::copy_params(enc_t_.params(), enc_.params());
  return loss;
}

float SacAgent::action_error(const TrainBatch& b) {
  const int n = b.size;
  encode(enc_, b.obs, b.proprio, n, px_o_, ws_enc_, h_);
  head_.mean(actor_.forward(h_, ws_pi_), a_);
  return (a_ - b.action).squaredNorm() / float(n);
}

void SacAgent::act(const uint8_t* images, const float* proprio, bool deterministic, float* action) {
  const PolicySpec& s = c_.spec;
  act_in_.resize(s.head_input(), 1);
  int row = 0;
  if (s.pixels()) {
    act_stacked_.resize(size_t(s.image_bytes()));
    stack_cameras(images, s.n_cameras, s.height, s.width, act_stacked_.data());
    nn::images_to_batch(act_stacked_.data(), 1, s.image_bytes(), s.pixel_scale, s.pixel_offset, act_px_);
    act_in_.topRows(s.feature_dim) = enc_.forward(act_px_, ws_act_enc_);
    row = s.feature_dim;
  }
  for (int i = 0; i < s.proprio_dim; ++i) act_in_(row + i, 0) = proprio[i];
  const nn::Matf& out = actor_.forward(act_in_, ws_act_);
  nn::Matf a, logp;
  if (deterministic) {
    head_.mean(out, a);
  } else {
    nn::TanhGaussian<float>::Cache cache;
    head_.sample(out, rng_, a, logp, cache);
  }
  for (int i = 0; i < s.action_dim; ++i) action[i] = a(i, 0);
}

std::vector<uint8_t> SacAgent::policy_bytes() {
  return encode_policy(c_.spec, nn::join(enc_.params(), actor_.params()));
}

std::vector<uint8_t> SacAgent::save_state() {
  AgentState st;
  st.params = nn::serialize_params(all_params());
  for (auto* o : {critic_opt_.get(), actor_opt_.get(), alpha_opt_.get(), bc_opt_.get()}) st.adams.push_back(save_adam(*o));
  st.updates = updates_, st.bc_updates = bc_updates_, st.rng = rng_;
  return encode_agent_state(kStateMagic, kStateVersion, st);
}

void SacAgent::load_state(const std::vector<uint8_t>& in) {
  const AgentState st = decode_agent_state(in, kStateMagic, kStateVersion, 4, "learner state");
  SacAgent check(c_);  // validate shapes on a scratch agent first: this one stays intact on error
  for (SacAgent* a : {&check, this}) {
    nn::deserialize_params(st.params, a->all_params());
    load_adam(*a->critic_opt_, st.adams[0]);
    load_adam(*a->actor_opt_, st.adams[1]);
    load_adam(*a->alpha_opt_, st.adams[2]);
    load_adam(*a->bc_opt_, st.adams[3]);
  }
  updates_ = st.updates, bc_updates_ = st.bc_updates, rng_ = st.rng;
}

}  // namespace lane::learner
