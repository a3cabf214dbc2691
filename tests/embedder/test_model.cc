// Gradient checks of every term of the LaNE loss (Eq. 7-9), both dynamics variants.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "embedder/model.h"

namespace lane::embedder {
namespace {

using Md = nn::Matd;

Md randm(Eigen::Index r, Eigen::Index c, std::mt19937& rng, double s = 1) {
  std::normal_distribution<double> n(0, s);
  Md m(r, c);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = n(rng);
  return m;
}

struct Case {
  Dynamics dyn;
  LossWeights lw;
  const char* name;
  nn::Act act = nn::Act::kTanh;  // smooth: finite differences never straddle a ReLU kink
  double tol = 1e-5;  // relative, floor 1e-2: FD round-off on a loss of ~100 is ~1e-8 absolute; a wrong term ~1e-1
  PixelGrid grid{};    // views > 0: spatial broadcast decoder onto this feature layout
};

void gradcheck(const Case& cs) {
  std::mt19937 rng(11);
  ModelSpec spec;
  const int fd = cs.grid.views > 0 ? cs.grid.dim() : 6;
  spec.feature_dim = fd;
  spec.latent_dim = 3;
  spec.action_dim = 2;
  spec.hidden = {5, 4};
  spec.decoder_grid = cs.grid;
  spec.broadcast_hidden = {4, 3};
  spec.dynamics = cs.dyn;
  spec.activation = cs.act;
  spec.recon_std = 0.5;
  spec.transition_noise = 1e-2;
  EmbedModel<double> m(spec, rng);
  // Larger transition weights than the identity-like init, so A = I + u v^T is exercised.
  for (auto* p : m.params())
    if (p->name.rfind("trans", 0) == 0) p->value = randm(p->value.rows(), p->value.cols(), rng, 0.4);
  const int n = 4;
  Md w = randm(fd, n, rng), a = randm(2, n, rng), w2 = randm(fd, n, rng), eps = randm(3, n, rng);
  const Md wp = w + randm(fd, n, rng, 0.3);  // a second view of w's records (contrastive term)
  const Md* pos = cs.lw.contrastive != 0 ? &wp : nullptr;
  m.zero_grad();
  const LossTerms t = m.loss(w, a, w2, eps, cs.lw, true, pos);
  ASSERT_TRUE(std::isfinite(t.total));
  ASSERT_GT(std::abs(t.total), 1e-3) << cs.name;
  for (auto* p : m.params()) {
    const Md analytic = p->grad;
    double worst = 0;
    for (Eigen::Index i = 0; i < p->value.size(); ++i) {
      const double keep = p->value.data()[i], h = 1e-6;
      p->value.data()[i] = keep + h;
      const double fp = m.loss(w, a, w2, eps, cs.lw, false, pos).total;
      p->value.data()[i] = keep - h;
      const double fm = m.loss(w, a, w2, eps, cs.lw, false, pos).total;
      p->value.data()[i] = keep;
      const double num = (fp - fm) / (2 * h), an = analytic.data()[i];
      worst = std::max(worst, std::abs(an - num) / std::max(1e-2, std::abs(an) + std::abs(num)));
    }
    EXPECT_LT(worst, cs.tol) << cs.name << ": " << p->name;
  }
}

TEST(ModelGrad, Reconstruction) { gradcheck({Dynamics::kLocallyLinear, {1, 0, 0, 0}, "recon"}); }
TEST(ModelGrad, ReconstructionNext) { gradcheck({Dynamics::kLocallyLinear, {0, 1, 0, 0}, "recon_next"}); }
TEST(ModelGrad, KlPrior) { gradcheck({Dynamics::kLocallyLinear, {0, 0, 1, 0}, "kl_prior"}); }
TEST(ModelGrad, DynamicsKlFullCovariance) { gradcheck({Dynamics::kLocallyLinear, {0, 0, 0, 1}, "dynamics"}); }
TEST(ModelGrad, AllTerms) { gradcheck({Dynamics::kLocallyLinear, {1, 1, 1, 0.7}, "all"}); }
TEST(ModelGrad, NonLinearAblation) { gradcheck({Dynamics::kNonLinear, {1, 1, 1, 0.7}, "nonlinear"}); }
TEST(ModelGrad, NonLinearDynamicsKl) { gradcheck({Dynamics::kNonLinear, {0, 0, 0, 1}, "nonlinear dyn"}); }
// InfoNCE between two views (embedder.objective), alone (tau 0.7) and with every ADM term.
TEST(ModelGrad, Contrastive) { gradcheck({Dynamics::kLocallyLinear, {0, 0, 0, 0, 1, 0.7}, "contrastive"}); }
TEST(ModelGrad, ContrastiveWithAllTerms) {
  gradcheck({Dynamics::kLocallyLinear, {1, 1, 1, 0.7, 0.5, 2}, "adm + contrastive"});
}

// InfoNCE by hand: an encoder whose mean is the 1-d feature itself, views x = y = (0, 1). Logits
// -|x_i - y_j|^2 / tau = [[0, -1/tau], [-1/tau, 0]], so both directions give log(1 + e^(-1/tau)):
// 0.313262 at tau 1, 0.126928 at tau 0.5; swapping one view's columns puts the far pair on the
// diagonal: 1/tau + log(1 + e^(-1/tau)) = 1.313262.
TEST(Model, ContrastiveHandValue) {
  std::mt19937 rng(1);
  ModelSpec spec;
  spec.feature_dim = 1;
  spec.latent_dim = 1;
  spec.action_dim = 1;
  spec.hidden = {};
  EmbedModel<double> m(spec, rng);
  auto ps = m.params();  // enc weight (2, 1), enc bias (2), ...
  ASSERT_EQ(ps[0]->name.rfind("enc", 0), 0u);
  ps[0]->value << 1, 0;
  ps[1]->value.setZero();
  Md w(1, 2), swapped(1, 2), a = Md::Zero(1, 2), eps = Md::Zero(1, 2);
  w << 0, 1;
  swapped << 1, 0;
  LossWeights lw{0, 0, 0, 0, 1, 1};
  EXPECT_NEAR(m.loss(w, a, w, eps, lw, false, &w).contrastive, std::log(1 + std::exp(-1.0)), 1e-12);
  EXPECT_NEAR(m.loss(w, a, w, eps, lw, false, &swapped).contrastive, 1 + std::log(1 + std::exp(-1.0)), 1e-12);
  lw.contrastive_tau = 0.5;
  EXPECT_NEAR(m.loss(w, a, w, eps, lw, false, &w).contrastive, std::log(1 + std::exp(-2.0)), 1e-12);
  EXPECT_NEAR(m.loss(w, a, w, eps, lw, false, &w).total, std::log(1 + std::exp(-2.0)), 1e-12);
  EXPECT_THROW(m.loss(w, a, w, eps, lw, false), nn::ShapeError);  // no second view
}

// ReLU (the default): kinks allow ~1e-5 finite-difference error; a wrong gradient scores ~1e-1.
TEST(ModelGrad, AllTermsRelu) { gradcheck({Dynamics::kLocallyLinear, {1, 1, 1, 0.7}, "relu", nn::Act::kRelu, 1e-3}); }

// Spatial broadcast decoder (decoder.h): two cameras (one-hot view inputs), and one camera.
TEST(ModelGrad, BroadcastDecoderAllTerms) {
  gradcheck({Dynamics::kLocallyLinear, {1, 1, 1, 0.7}, "broadcast", nn::Act::kTanh, 1e-5, PixelGrid{2, 2, 3, 2}});
}
TEST(ModelGrad, BroadcastDecoderOneCamera) {
  gradcheck({Dynamics::kLocallyLinear, {1, 1, 0, 0}, "broadcast 1 view", nn::Act::kTanh, 1e-5, PixelGrid{1, 3, 2, 3}});
}

// The broadcast decoder writes pixel (view, y, x) channel c to feature (view*H*W + y*W + x)*C + c,
// the `pixels` layout, with x, y in [-1, 1]: a linear per-pixel net (no hidden layer) set to
// channel 0 = x, channel 1 = y + camera 1, channel 2 = z_0, and one background value show it.
TEST(Model, BroadcastDecoderLayout) {
  const PixelGrid g{2, 2, 3, 3};
  FeatureDecoder<double> dec(1, g.dim(), {}, nn::Act::kTanh, g);
  auto ps = dec.params();  // weight (3, 1 + 2 + 2), bias (3), background (24)
  ASSERT_EQ(ps.size(), 3u);
  ASSERT_EQ(ps[0]->value.rows(), 3);
  ASSERT_EQ(ps[0]->value.cols(), 5);
  ps[0]->value.setZero();
  ps[1]->value.setZero();
  ps[2]->value.setZero();
  ps[2]->value(5, 0) = 0.5;  // feature 5 = pixel (0, 0, 1) channel 2
  ps[0]->value(0, 1) = 1;  // x
  ps[0]->value(1, 2) = 1;  // y
  ps[0]->value(1, 4) = 1;  // camera 1
  ps[0]->value(2, 0) = 1;  // z_0
  Md z(1, 2);
  z << 0.25, -2;
  typename FeatureDecoder<double>::Workspace ws;
  const Md w = dec.forward(z, ws);
  ASSERT_EQ(w.rows(), g.dim());
  ASSERT_EQ(w.cols(), 2);
  for (int b = 0; b < 2; ++b)
    for (int v = 0; v < 2; ++v)
      for (int y = 0; y < 2; ++y)
        for (int x = 0; x < 3; ++x) {
          const int f = ((v * 2 + y) * 3 + x) * 3;
          EXPECT_DOUBLE_EQ(w(f, b), -1 + x) << f;
          EXPECT_DOUBLE_EQ(w(f + 1, b), (y == 0 ? -1 : 1) + v) << f;
          EXPECT_DOUBLE_EQ(w(f + 2, b), z(0, b) + (f == 3 ? 0.5 : 0)) << f;
        }
  EXPECT_THROW(FeatureDecoder<double>(1, g.dim() + 1, {}, nn::Act::kTanh, g), nn::ShapeError);
}

TEST(Model, KlPriorHandValue) {
  // With a zero encoder (mu = 0, raw log-std 0 -> log sigma = (lo+hi)/2), KL = k/2 (s^2 - 1 - 2 log s).
  std::mt19937 rng(1);
  ModelSpec spec;
  spec.feature_dim = 3;
  spec.latent_dim = 2;
  spec.action_dim = 1;
  spec.hidden = {4};
  spec.log_std_min = -1;
  spec.log_std_max = 1;  // log sigma = 0 -> KL prior 0
  EmbedModel<double> m(spec, rng);
  for (auto* p : m.params())
    if (p->name.rfind("enc", 0) == 0) p->value.setZero();
  Md w = Md::Ones(3, 2), a = Md::Zero(1, 2), eps = Md::Zero(2, 2);
  EXPECT_NEAR(m.loss(w, a, w, eps, {}, false).kl_prior, 0.0, 1e-12);
  spec.log_std_min = -2;
  spec.log_std_max = 0;  // log sigma = -1: per dim 0.5 (e^-2 - 1 + 2)
  EmbedModel<double> m2(spec, rng);
  for (auto* p : m2.params())
    if (p->name.rfind("enc", 0) == 0) p->value.setZero();
  EXPECT_NEAR(m2.loss(w, a, w, eps, {}, false).kl_prior, 2 * 0.5 * (std::exp(-2.0) + 1), 1e-12);
}

TEST(Model, ShapeMismatchThrows) {
  std::mt19937 rng(1);
  ModelSpec spec;
  spec.feature_dim = 4;
  spec.hidden = {8};
  EmbedModel<float> m(spec, rng);
  nn::Matf w = nn::Matf::Zero(5, 2), mu;
  EmbedModel<float>::EncodeWorkspace ws;
  EXPECT_THROW(m.encode_mean(nn::cmap(w), mu, ws), nn::ShapeError);
}

}  // namespace
}  // namespace lane::embedder
