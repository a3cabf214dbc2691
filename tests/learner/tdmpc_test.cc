// TD-MPC's losses on numbers checkable by hand, finite-difference checks of every path of the
// model's backward pass (encoder branches, rollout through time, policy through Q), the EMA, and
// the agent's state round trip.
#include <gtest/gtest.h>

#include <cmath>

#include "../nn/gradcheck.h"
#include "core/nn/optim.h"
#include "learner/tdmpc_agent.h"
#include "learner/tdmpc_batch.h"

namespace lane::learner {
namespace {

using nn::Matd;
using nn::Matf;
using nn::testing::numeric_grad;
using nn::testing::random_mat;
using nn::testing::rel_err;

Matd row(std::initializer_list<double> v) {
  Matd m(1, Eigen::Index(v.size()));
  Eigen::Index i = 0;
  for (double x : v) m(0, i++) = x;
  return m;
}
Matd col(std::initializer_list<double> v) { return row(v).transpose(); }

TEST(Tdmpc, TemporalWeightsArePowersOfRho) {
  const auto w = temporal_weights(0.5, 4);
  ASSERT_EQ(w.size(), 4u);
  EXPECT_DOUBLE_EQ(w[0], 1.0);
  EXPECT_DOUBLE_EQ(w[1], 0.5);
  EXPECT_DOUBLE_EQ(w[2], 0.25);
  EXPECT_DOUBLE_EQ(w[3], 0.125);
}

// One sequence, H = 2, latent 2, coefficients as MoDem (c_cons 2, c_rew 0.5, c_val 0.1, rho 0.5):
//   t=0: Q1 1, Q2 0, y 1 -> 0 + 1 = 1;  t=1: Q1 2, Q2 2, y 0 -> 4 + 4 = 8;  V = 1 + 0.5 * 8 = 5
//   R^ (0.5, 1) against r (0, 0): R = 0.25 + 0.5 * 1 = 0.75
//   z_1 (1, 0) vs zbar (0, 0): mean 0.5;  z_2 (1, 1) vs (0, 1): 0.5;  C = 0.5 + 0.5 * 0.5 = 0.75
//   total = 2 * 0.75 + 0.5 * 0.75 + 0.1 * 5 = 2.375;  priority = (0 + 1) + 0.5 (2 + 2) = 3
SeqTerms<double> two_step_terms() {
  SeqTerms<double> s;
  s.q1 = {row({1}), row({2})};
  s.q2 = {row({0}), row({2})};
  s.y = {row({1}), row({0})};
  s.r_hat = {row({0.5}), row({1})};
  s.r = {row({0}), row({0})};
  s.z_pred = {col({1, 0}), col({1, 1})};
  s.z_target = {col({0, 0}), col({0, 1})};
  return s;
}

TEST(Tdmpc, SequenceLossOnATwoStepSequenceByHand) {
  const TdmpcCoefs<double> c;
  const SeqLoss<double> l = sequence_loss(two_step_terms(), row({1}), c);
  EXPECT_DOUBLE_EQ(l.value, 5.0);
  EXPECT_DOUBLE_EQ(l.reward, 0.75);
  EXPECT_DOUBLE_EQ(l.consistency, 0.75);
  EXPECT_DOUBLE_EQ(l.loss, 2.375);
  EXPECT_DOUBLE_EQ(l.priority(0, 0), 3.0);
  // Gradients of L / H (H = 2): dQ = 2 rho^t c_val (Q - y) / 2, dR^ = 2 rho^t c_rew (R^ - r) / 2,
  // dz = 2 rho^t c_cons (z - zbar) / (latent 2) / 2.
  EXPECT_DOUBLE_EQ(l.dq1[0](0, 0), 0.0);
  EXPECT_DOUBLE_EQ(l.dq2[0](0, 0), -0.1);
  EXPECT_DOUBLE_EQ(l.dq1[1](0, 0), 0.1);
  EXPECT_DOUBLE_EQ(l.dq2[1](0, 0), 0.1);
  EXPECT_DOUBLE_EQ(l.dr_hat[0](0, 0), 0.25);
  EXPECT_DOUBLE_EQ(l.dr_hat[1](0, 0), 0.25);
  EXPECT_DOUBLE_EQ(l.dz_pred[0](0, 0), 1.0);
  EXPECT_DOUBLE_EQ(l.dz_pred[0](1, 0), 0.0);
  EXPECT_DOUBLE_EQ(l.dz_pred[1](0, 0), 0.5);
  EXPECT_DOUBLE_EQ(l.dz_pred[1](1, 0), 0.0);
}

TEST(Tdmpc, SequenceLossWeightsAndClamp) {
  TdmpcCoefs<double> c;
  // The PER weight scales the loss and every gradient: 0.5 -> 1.1875.
  SeqLoss<double> l = sequence_loss(two_step_terms(), row({0.5}), c);
  EXPECT_DOUBLE_EQ(l.loss, 1.1875);
  EXPECT_DOUBLE_EQ(l.dq2[0](0, 0), -0.05);
  // Clamp at 1: V = 5 and the others (0.75) -> total 2 * 0.75 + 0.5 * 0.75 + 0.1 * 1 = 1.975, and
  // the clamped value term passes no gradient; priority clamps to 1 as well.
  c.clamp = 1;
  l = sequence_loss(two_step_terms(), row({1}), c);
  EXPECT_DOUBLE_EQ(l.loss, 1.975);
  EXPECT_DOUBLE_EQ(l.dq2[0](0, 0), 0.0);
  EXPECT_DOUBLE_EQ(l.dq1[1](0, 0), 0.0);
  EXPECT_DOUBLE_EQ(l.dr_hat[0](0, 0), 0.25);
  EXPECT_DOUBLE_EQ(l.priority(0, 0), 1.0);
  // Two sequences: the batch mean. The second predicts every target exactly except Q1 at t = 0,
  // one too high: V = 1, total 0.1 * 1.
  c.clamp = 1e4;
  SeqTerms<double> s2 = two_step_terms();
  for (size_t t = 0; t < 2; ++t) {
    for (auto* v : {&s2.q1[t], &s2.q2[t], &s2.r_hat[t]}) v->conservativeResize(1, 2);
    s2.y[t] = s2.y[t].replicate(1, 2).eval();
    s2.r[t] = s2.r[t].replicate(1, 2).eval();
    s2.q1[t](0, 1) = s2.q2[t](0, 1) = s2.y[t](0, 1);
    s2.r_hat[t](0, 1) = s2.r[t](0, 1);
    s2.z_target[t] = s2.z_target[t].replicate(1, 2).eval();
    s2.z_pred[t].conservativeResize(2, 2);
    s2.z_pred[t].col(1) = s2.z_target[t].col(1);
  }
  s2.q1[0](0, 1) += 1;
  l = sequence_loss(s2, Matd(Matd::Ones(1, 2)), c);
  EXPECT_DOUBLE_EQ(l.loss, (2.375 + 0.1) / 2);
  EXPECT_DOUBLE_EQ(l.priority(0, 1), 1.0);
}

TdmpcSpec tiny_spec(bool pixels) {
  TdmpcSpec s;
  s.obs.n_cameras = pixels ? 1 : 0;
  s.obs.height = s.obs.width = 7;
  s.obs.strides = {2};
  s.obs.filters = 2;
  s.obs.proprio_dim = pixels ? 2 : 3;
  s.obs.action_dim = 2;
  s.latent_dim = 3;
  s.enc_dim = 4;
  s.mlp_dim = 5;
  return s;
}

// dL/dtheta of model_loss against central differences of L, for every parameter tensor: the
// encoder (conv + state branches summed, then the fuse MLP; or the state MLP alone), and the
// rollout z_{t+1} = d(z_t, a_t) whose gradient flows back through every step.
void check_model_loss(bool pixels) {
  nn::set_num_threads(1);
  std::mt19937 rng(5);
  const TdmpcSpec spec = tiny_spec(pixels);
  TdmpcModel<double> m(spec);
  m.init(rng);
  // Non-zero last layers (TD-MPC zeroes R's and Q's; the check needs every path live).
  for (auto* p : m.params()) p->value += random_mat(p->value.rows(), p->value.cols(), rng, 0.3);
  const int B = 3, H = 2;
  SeqInputs<double> in;
  in.pixels0 = random_mat(pixels ? spec.obs.height * spec.obs.width * 3 : 0, B, rng);
  in.proprio0 = random_mat(spec.obs.proprio_dim, B, rng);
  for (int t = 0; t < H; ++t) in.action.push_back(random_mat(2, B, rng, 0.5));
  SeqWorkspace<double> ws;
  for (int t = 0; t < H; ++t) {
    ws.terms.y.push_back(random_mat(1, B, rng));
    ws.terms.r.push_back(random_mat(1, B, rng));
    ws.terms.z_target.push_back(random_mat(3, B, rng));
  }
  const Matd w = row({1.0, 0.5, 2.0});
  const TdmpcCoefs<double> c;
  auto loss = [&] { return model_loss(m, in, w, c, ws).loss; };
  nn::zero_grad(m.params());
  loss();
  // Analytic gradients first: every evaluation of loss() below accumulates into the gradients.
  std::vector<Matd> grads;
  for (auto* p : m.params()) grads.push_back(p->grad * double(H));  // model_loss's gradients are of L / H
  size_t i = 0;
  for (auto* p : m.params()) {
    const Matd analytic = grads[i++];
    if (p->name.rfind("pi.", 0) == 0) {
      EXPECT_EQ(analytic.norm(), 0.0) << p->name << ": pi is not in the model loss";
      continue;
    }
    // A wrong path scores ~1e-1; the rollout of ELU layers through two steps leaves ~1e-6 of
    // finite-difference noise on the right one.
    EXPECT_LT(rel_err(analytic, numeric_grad(p->value, loss)), 1e-5) << "dL/d " << p->name;
  }
}

TEST(Tdmpc, ModelLossGradientsFromState) { check_model_loss(false); }
TEST(Tdmpc, ModelLossGradientsFromPixelsAndProprio) { check_model_loss(true); }

TEST(Tdmpc, PolicyLossGradientsReachPiOnly) {
  nn::set_num_threads(1);
  std::mt19937 rng(9);
  TdmpcModel<double> m(tiny_spec(false));
  m.init(rng);
  for (auto* p : m.params()) p->value += random_mat(p->value.rows(), p->value.cols(), rng, 0.3);
  std::vector<Matd> zs, eps;
  for (int t = 0; t < 3; ++t) zs.push_back(random_mat(3, 4, rng)), eps.push_back(random_mat(2, 4, rng));
  auto loss = [&] { return policy_loss<double>(m, zs, eps, 0.05, 0.5); };
  nn::zero_grad(m.params());
  loss();
  for (auto* p : m.q_params()) EXPECT_EQ(p->grad.norm(), 0.0) << p->name;
  std::vector<Matd> grads;
  for (auto* p : m.pi_params()) grads.push_back(p->grad);
  size_t i = 0;
  for (auto* p : m.pi_params()) {
    const Matd analytic = grads[i++];
    EXPECT_LT(rel_err(analytic, numeric_grad(p->value, loss)), 1e-6) << "dL/d " << p->name;
  }
  // The loss itself: -sum_t rho^t mean min(Q1, Q2)(z_t, pi(z_t)), recomputed here.
  double expect = 0;
  for (int t = 0; t < 3; ++t) {
    typename nn::Sequential<double>::Workspace w1, w2, w3;
    Matd a, za;
    pi_action<double>(m.pi().forward(zs[size_t(t)], w1), 0.05, eps[size_t(t)], a);
    nn::concat_features<double>(zs[size_t(t)], a, za);
    expect -= std::pow(0.5, t) * m.q1().forward(za, w2).cwiseMin(m.q2().forward(za, w3)).mean();
  }
  EXPECT_NEAR(loss(), expect, 1e-12);
}

TEST(Tdmpc, PiActionAddsClippedNoiseInsideTheActionRange) {
  const Matd out = row({0.0, 10.0, -10.0});
  const Matd eps = row({100.0, 1.0, -1.0});
  Matd a;
  pi_action<double>(out, 0.05, eps, a);
  EXPECT_DOUBLE_EQ(a(0, 0), 0.3);         // tanh 0 + clip(0.05 * 100, 0.3)
  EXPECT_DOUBLE_EQ(a(0, 1), 1.0 - 1e-6);  // clamped to the open range
  EXPECT_DOUBLE_EQ(a(0, 2), -1.0 + 1e-6);
  pi_action<double>(out, 0.0, eps, a);
  EXPECT_DOUBLE_EQ(a(0, 0), 0.0);
  EXPECT_DOUBLE_EQ(a(0, 1), std::tanh(10.0));
}

TdmpcConfig tiny_agent_config(bool pixels) {
  TdmpcConfig c;
  c.spec = tiny_spec(pixels);
  c.spec.obs.height = c.spec.obs.width = 12;
  c.spec.obs.n_cameras = pixels ? 2 : 0;
  c.batch_size = 4;
  c.horizon = 2;
  c.aug_pad = 2;
  return c;
}

SeqBatch random_seq_batch(const TdmpcConfig& c, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  SeqBatch b;
  b.size = c.batch_size;
  const int H = c.horizon, n = b.size;
  for (int t = 0; t <= H; ++t) {
    if (c.spec.pixels()) {
      std::vector<uint8_t> img(size_t(n) * size_t(c.spec.obs.image_bytes()));
      for (auto& p : img) p = uint8_t(rng() & 255);
      b.obs.push_back(img);
    }
    b.proprio.push_back(Matf::NullaryExpr(c.spec.obs.proprio_dim, n, [&] { return u(rng); }));
    if (t == H) break;
    b.action.push_back(Matf::NullaryExpr(c.spec.action_dim(), n, [&] { return u(rng); }));
    b.reward.push_back(Matf::Zero(1, n));
    b.not_done.push_back(Matf::Ones(1, n));
  }
  b.reward.back()(0, 0) = 1, b.not_done.back()(0, 0) = 0;  // one sequence ends at the goal
  b.weight = Matf::Ones(1, n);
  return b;
}

// The EMA: unchanged after the first update (update_freq 2), then
// target = (1 - tau) target + tau model, entry by entry.
TEST(Tdmpc, TargetIsAnExponentialMovingAverageEveryOtherUpdate) {
  nn::set_num_threads(1);
  const TdmpcConfig c = tiny_agent_config(false);
  TdmpcAgent agent(c);
  const auto ps = agent.all_params();
  const size_t half = ps.size() / 2;
  std::vector<Matf> target0;
  for (size_t i = half; i < ps.size(); ++i) target0.push_back(ps[i]->value);
  for (size_t i = 0; i < half; ++i) ASSERT_EQ((ps[i]->value - target0[i]).norm(), 0.f) << "starts as a copy";
  agent.update(random_seq_batch(c, 1));
  for (size_t i = half; i < ps.size(); ++i) ASSERT_EQ((ps[i]->value - target0[i - half]).norm(), 0.f);
  agent.update(random_seq_batch(c, 2));
  double moved = 0;
  for (size_t i = 0; i < half; ++i) {
    const Matf expect = (1 - c.tau) * target0[i] + c.tau * ps[i]->value;
    EXPECT_LT((ps[half + i]->value - expect).cwiseAbs().maxCoeff(), 1e-6f) << ps[half + i]->name;
    moved += (ps[half + i]->value - target0[i]).norm();
  }
  EXPECT_GT(moved, 0.0);
}

TEST(Tdmpc, AgentUpdatesFromPixelsAndRestoresItsState) {
  nn::set_num_threads(1);
  const TdmpcConfig c = tiny_agent_config(true);
  TdmpcAgent a(c), b(c);
  EXPECT_GT(a.bc_update(random_seq_batch(c, 3)), 0.f);
  for (uint32_t i = 0; i < 3; ++i) {
    const TdmpcUpdateInfo info = a.update(random_seq_batch(c, 10 + i));
    EXPECT_TRUE(std::isfinite(info.loss));
    EXPECT_GT(info.loss, 0.f);
    EXPECT_EQ(info.priority.size(), size_t(c.batch_size));
  }
  b.load_state(a.save_state());
  const TdmpcUpdateInfo ia = a.update(random_seq_batch(c, 20)), ib = b.update(random_seq_batch(c, 20));
  EXPECT_EQ(ia.loss, ib.loss);
  EXPECT_EQ(ia.pi_loss, ib.pi_loss);
  EXPECT_EQ(a.updates(), 4);  // BC steps are not updates
  // Bad bytes are refused and leave the agent as it was.
  std::vector<uint8_t> bytes = a.save_state();
  bytes.resize(bytes.size() / 2);
  EXPECT_THROW(b.load_state(bytes), nn::FormatError);
  TdmpcConfig other = c;
  other.spec.latent_dim = 4;
  TdmpcAgent d(other);
  EXPECT_THROW(d.load_state(a.save_state()), nn::FormatError);
  EXPECT_EQ(a.update(random_seq_batch(c, 21)).loss, b.update(random_seq_batch(c, 21)).loss);
  // Inconsistent sequences are refused before anything is read out of bounds.
  SeqBatch bad = random_seq_batch(c, 22);
  bad.action[1] = Matf::Zero(1, c.batch_size);
  EXPECT_THROW(a.update(bad), std::invalid_argument);
  bad = random_seq_batch(c, 22);
  bad.obs[2].resize(10);
  EXPECT_THROW(a.update(bad), std::invalid_argument);
  EXPECT_THROW(a.bc_update(bad = SeqBatch()), std::invalid_argument);
}

// Two windows of H = 2 from the replay's window-major layout, with two 2 x 2 cameras: s_t is
// element t's o (t < H) and the last element's o' (t = H); the weight is the first element's.
TEST(Tdmpc, WindowBatchBecomesSequences) {
  TdmpcSpec spec = tiny_spec(false);
  spec.obs.n_cameras = 2;
  spec.obs.height = spec.obs.width = 2;
  Batch b;
  b.seq_len = 2;
  b.n_cameras = 2, b.height = 2, b.width = 2, b.action_dim = 2, b.proprio_dim = 3;
  b.resize(4);
  const size_t img = 2 * 2 * 2 * 3;
  for (size_t k = 0; k < 4; ++k) {
    b.ids[k] = int64_t(100 + k);
    b.episode_id[k] = int64_t(k / 2), b.step[k] = int32_t(k % 2 + 1);
    for (size_t p = 0; p < img; ++p) b.obs[k * img + p] = uint8_t(10 * k + (p < img / 2 ? 0 : 1)),
                                     b.next_obs[k * img + p] = uint8_t(10 * k + 5);
    for (size_t j = 0; j < 3; ++j) b.proprio[k * 3 + j] = float(k), b.next_proprio[k * 3 + j] = float(k) + 0.5f;
    b.actions[k * 2] = 0.1f * float(k), b.actions[k * 2 + 1] = -0.1f * float(k);
    b.reward_dense[k] = float(k), b.weights[k] = k % 2 ? 0.25f : 0.5f + 0.1f * float(k);
  }
  b.terminal[3] = 1;
  b.is_demo[0] = b.is_demo[1] = 1;
  SeqBatch s;
  std::string why;
  ASSERT_TRUE(from_window_batch(b, spec, 2, s, &why)) << why;
  ASSERT_EQ(s.size, 2);
  ASSERT_EQ(s.horizon(), 2);
  ASSERT_EQ(s.obs.size(), 3u);
  EXPECT_EQ(s.demos, 1);
  EXPECT_EQ(s.ids, b.ids);
  EXPECT_FLOAT_EQ(s.weight(0, 0), 0.5f);  // element 0's, not element 1's 0.25
  EXPECT_FLOAT_EQ(s.weight(0, 1), 0.7f);  // element 2's
  // window 1 (elements 2, 3): s_0 = o of 2, s_1 = o of 3, s_2 = o' of 3
  EXPECT_FLOAT_EQ(s.proprio[0](0, 1), 2.f);
  EXPECT_FLOAT_EQ(s.proprio[1](0, 1), 3.f);
  EXPECT_FLOAT_EQ(s.proprio[2](0, 1), 3.5f);
  EXPECT_FLOAT_EQ(s.action[1](1, 1), -0.3f);
  EXPECT_FLOAT_EQ(s.reward[1](0, 1), 3.f);
  EXPECT_FLOAT_EQ(s.not_done[1](0, 1), 0.f);
  EXPECT_FLOAT_EQ(s.not_done[0](0, 1), 1.f);
  // images stacked HWC: pixel 0 of window 1 at s_1 is camera 0's byte (30) then camera 1's (31)
  const size_t off = img;  // window 1
  EXPECT_EQ(s.obs[1][off + 0], 30);
  EXPECT_EQ(s.obs[1][off + 3], 31);
  EXPECT_EQ(s.obs[2][off + 0], 35);
  EXPECT_EQ(s.obs[0][0], 0);
  // Refused: another window length, NaN, an action outside [-1, 1].
  EXPECT_FALSE(from_window_batch(b, spec, 3, s, &why));
  EXPECT_NE(why.find("windows of 2"), std::string::npos) << why;
  Batch bad = b;
  bad.proprio[5] = std::nanf("");
  EXPECT_FALSE(from_window_batch(bad, spec, 2, s, &why));
  bad = b;
  bad.actions[0] = 2.f;
  EXPECT_FALSE(from_window_batch(bad, spec, 2, s, &why));
}

}  // namespace
}  // namespace lane::learner
