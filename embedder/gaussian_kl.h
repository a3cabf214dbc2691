// Closed-form KL divergences of the LaNE dynamics loss (paper Eq. 8) with their gradients:
// KL( N(m1, S1) || N(m2, diag(exp(2 log_s2))) ) with a full covariance S1 = A diag(d) A^T + eta I,
// the predicted next-latent distribution of Eq. 5 (A = I + u v^T for the locally linear model).
// Pure functions on one sample (k-vectors, k x k matrices); thread-safe.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>

namespace lane::embedder {

template <class T>
using KVec = Eigen::Matrix<T, Eigen::Dynamic, 1>;
template <class T>
using KMat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;

// Gradients of full_kl w.r.t. each input (resized by the call).
template <class T>
struct FullKlGrad {
  KVec<T> m1, d, m2, log_s2;
  KMat<T> a;
};

// KL = 0.5 [ tr(S2^-1 S1) + (m2-m1)^T S2^-1 (m2-m1) - k + log det S2 - log det S1 ],
// S1 = A diag(d) A^T + eta I (d > 0: the encoder variances Sigma), S2 = diag(exp(2 log_s2)).
// log det S1 by Cholesky (for eta = 0 it equals 2 log|1 + v^T u| + sum log d). When grad is
// non-null it receives dKL/d(each input). Returns NaN when S1 is not positive definite.
template <class T>
T full_kl(const KVec<T>& m1, const KMat<T>& a, const KVec<T>& d, T eta, const KVec<T>& m2,
          const KVec<T>& log_s2, FullKlGrad<T>* grad);

// A = I + u v^T (paper 7.10: low-rank locally linear transition).
template <class T>
KMat<T> low_rank_a(const KVec<T>& u, const KVec<T>& v);

}  // namespace lane::embedder
