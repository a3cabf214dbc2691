// Losses and probabilistic heads with their gradients: MSE, diagonal-Gaussian log-likelihood,
// KL of diagonal Gaussians, and the tanh-squashed diagonal Gaussian policy of SAC. All work on
// (features, batch) matrices; gradient outputs are resized and overwritten (not accumulated).
// Stateless functions; the policy head keeps what backward needs in a caller-owned cache.
#pragma once

#include <random>

#include "core/nn/tensor.h"

namespace lane::nn {

// mean((pred - target)^2) over all elements; *dpred = dL/dpred (if non-null).
template <class T>
T mse(const Mat<T>& pred, const Mat<T>& target, Mat<T>* dpred);

// Per-sample log N(x; mu, diag(exp(log_std))^2) = sum_i -0.5 ((x-mu)/s)^2 - log s - 0.5 log 2pi.
// logp: (1, B).
template <class T>
void gaussian_log_prob(const Mat<T>& x, const Mat<T>& mu, const Mat<T>& log_std, Mat<T>& logp);
// Given dL/dlogp (1, B): gradients w.r.t. x, mu, log_std (any may be null).
template <class T>
void gaussian_log_prob_backward(const Mat<T>& x, const Mat<T>& mu, const Mat<T>& log_std, const Mat<T>& dlogp,
                                Mat<T>* dx, Mat<T>* dmu, Mat<T>* dlog_std);

// Per-sample KL( N(mu1, s1^2) || N(mu2, s2^2) ), diagonal, s = exp(log_std):
// sum_i log s2 - log s1 + (s1^2 + (mu1 - mu2)^2) / (2 s2^2) - 1/2.  kl: (1, B).
template <class T>
void kl_diag_gaussian(const Mat<T>& mu1, const Mat<T>& log_std1, const Mat<T>& mu2, const Mat<T>& log_std2,
                      Mat<T>& kl);
template <class T>
void kl_diag_gaussian_backward(const Mat<T>& mu1, const Mat<T>& log_std1, const Mat<T>& mu2,
                               const Mat<T>& log_std2, const Mat<T>& dkl, Mat<T>* dmu1, Mat<T>* dlog_std1,
                               Mat<T>* dmu2, Mat<T>* dlog_std2);

// SAC policy head on a raw network output `out` of shape (2A, B): rows [0, A) are the mean mu,
// rows [A, 2A) a raw log-std squashed as in DrQ: log_std = lo + (hi - lo)(tanh(raw) + 1)/2.
// Sample with reparameterization u = mu + exp(log_std) * eps, a = tanh(u); log-prob with the
// tanh correction log pi(a) = log N(u; mu, std) - sum log(1 - tanh(u)^2) (SAC, Haarnoja 2018, Eq. 21).
template <class T>
class TanhGaussian {
 public:
  struct Cache {
    Mat<T> eps, log_std, tanh_raw, action, u;
  };
  TanhGaussian(int action_dim, T log_std_min = T(-10), T log_std_max = T(2))
      : a_(action_dim), lo_(log_std_min), hi_(log_std_max) {}
  int action_dim() const { return a_; }

  // Draws eps ~ N(0, I) from rng; action (A, B) in (-1, 1), log_prob (1, B).
  void sample(const Mat<T>& out, std::mt19937& rng, Mat<T>& action, Mat<T>& log_prob, Cache& c) const;
  // Same with a given eps (A, B), for tests and replaying noise.
  void sample_with(const Mat<T>& out, const Mat<T>& eps, Mat<T>& action, Mat<T>& log_prob, Cache& c) const;
  // Deterministic action tanh(mu) (evaluation); dmu of a loss on it is d * (1 - a^2).
  void mean(const Mat<T>& out, Mat<T>& action) const;
  // From dL/daction (A, B) and dL/dlog_prob (1, B) of the last sample into c: dL/dout (2A, B).
  void backward(const Mat<T>& daction, const Mat<T>& dlog_prob, const Cache& c, Mat<T>& dout) const;

 private:
  void forward(const Mat<T>& out, Mat<T>& action, Mat<T>& log_prob, Cache& c) const;
  int a_;
  T lo_, hi_;
};

extern template class TanhGaussian<float>;
extern template class TanhGaussian<double>;

}  // namespace lane::nn
