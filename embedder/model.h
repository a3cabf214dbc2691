// The LaNE embedding model (paper 4.2, Fig. 3): encoder E(w) -> (mu, log_sigma), decoder
// D(z) -> w_hat, transition M(z) -> (u, v, B, c) with A = I + u v^T (or a non-linear MLP
// ablation), and the training loss of Eq. 7-9 with a hand-written backward pass. Templated on
// the scalar (float in use, double for gradient checks). Owns its networks; not thread-safe
// (encode_mean is const and may run concurrently with distinct workspaces).
#pragma once

#include <random>
#include <string>
#include <vector>

#include "core/nn/nn.h"
#include "embedder/decoder.h"

namespace lane::embedder {

enum class Dynamics { kLocallyLinear, kNonLinear };

struct ModelSpec {
  int feature_dim = 0;               // dims of w (frozen features)
  int latent_dim = 16;               // paper 7.10
  int action_dim = 7;
  std::vector<int> hidden{256, 256, 256};  // encoder / decoder / transition hidden layers
  Dynamics dynamics = Dynamics::kLocallyLinear;
  // Decoder shape: grid.views == 0 -> the paper's MLP (hidden above); else a spatial broadcast
  // decoder for `pixels` features of this layout, with its own per-pixel MLP (decoder.h).
  PixelGrid decoder_grid;
  std::vector<int> broadcast_hidden{32, 32};
  nn::Act activation = nn::Act::kRelu;  // hidden activation (tanh in gradient checks: no kinks)
  double transition_noise = 1e-3;    // eta: variance added to A Sigma A^T
  double recon_std = 0.1;            // sigma of p(w|z) = N(D(z), sigma^2 I)
  double log_std_min = -6, log_std_max = 2;  // encoder log-std squashing range (tanh, as DrQ)
};

// Weights of the four loss terms (1, 1, 1, lambda in Eq. 9); zero a term to check it alone. A
// fifth, contrastive, is ours (not the paper's; embedder.objective): InfoNCE between the latent
// means of two augmented views of the same records, logits -||mu_i - mu+_j||^2 / tau, so the
// Euclidean distance the bonus uses is the one trained; symmetric, the mean of both directions.
struct LossWeights {
  double recon = 1, recon_next = 1, kl_prior = 1, dynamics = 1;
  double contrastive = 0, contrastive_tau = 1;
};

// Per-sample means over the batch.
struct LossTerms {
  double total = 0;
  double recon = 0;       // -log p(w|z) up to a constant: ||w - D(z)||^2 / (2 sigma^2)
  double recon_next = 0;  // -log p(w'|z_hat')
  double kl_prior = 0;    // KL(q(z|w) || N(0, I))
  double dynamics = 0;    // KL(q(z_hat'|z, a) || q(z'|w'))
  double recon_mse = 0;   // mean squared error per feature of D(z) (early stopping)
  double contrastive = 0; // InfoNCE of the two views (0 when its weight is 0)
};

template <class T>
class EmbedModel {
 public:
  using MatT = nn::Mat<T>;
  struct EncodeWorkspace {
    typename nn::Sequential<T>::Workspace ws;
  };

  EmbedModel(const ModelSpec& spec, std::mt19937& rng);
  const ModelSpec& spec() const { return spec_; }
  nn::ParamList<T> params();
  // Output size of M.
  int transition_out() const;

  // mu of q(z|w) for a batch w (feature_dim, B) -> (latent_dim, B). The distance uses mu (Eq. 10).
  void encode_mean(nn::CMap<T> w, MatT& mu, EncodeWorkspace& ws) const;
  // mu and log_sigma.
  void encode(nn::CMap<T> w, MatT& mu, MatT& log_std, EncodeWorkspace& ws) const;
  // Decoder on a latent batch.
  void decode(const MatT& z, MatT& w_hat) const;
  // The transition's mean prediction for latent points z (latent_dim, B) and actions a: Eq. 4-5's
  // A z + B a + c with (A, B, c) = M(z), A = I + u v^T (the non-linear ablation: z + f(z, a)).
  // For planning in the latent space (the E2C baseline, embedder/e2c.h).
  void predict_mean(const MatT& z, const MatT& a, MatT& z_next, EncodeWorkspace& ws) const;

  // Loss of Eq. 9 on a batch of transitions (w, a, w'), with the reparameterization noise eps
  // (latent_dim, B) for z = mu + sigma * eps. With backward, accumulates dL/dparams (call
  // zero_grad first). w_pos: another view of w's records, required when lw.contrastive > 0.
  // Throws nn::ShapeError on inconsistent shapes.
  LossTerms loss(const MatT& w, const MatT& a, const MatT& w_next, const MatT& eps, const LossWeights& lw,
                 bool backward, const MatT* w_pos = nullptr);
  void zero_grad() { nn::zero_grad(params()); }

 private:
  void split_encoder(const MatT& out, MatT& mu, MatT& log_std, MatT* dsquash) const;
  ModelSpec spec_;
  nn::Sequential<T> enc_, trans_;
  FeatureDecoder<T> dec_;
  // Workspaces of the training loss (enc w, enc w', enc w_pos, transition, dec z, dec z_hat').
  typename nn::Sequential<T>::Workspace ws_e_, ws_e2_, ws_e3_, ws_m_;
  typename FeatureDecoder<T>::Workspace ws_d_, ws_d2_;
};

extern template class EmbedModel<float>;
extern template class EmbedModel<double>;

}  // namespace lane::embedder
