#include "embedder/gaussian_kl.h"

#include <Eigen/Cholesky>

#include <cmath>
#include <limits>

namespace lane::embedder {

template <class T>
T full_kl(const KVec<T>& m1, const KMat<T>& a, const KVec<T>& d, T eta, const KVec<T>& m2,
          const KVec<T>& log_s2, FullKlGrad<T>* grad) {
  const Eigen::Index k = m1.size();
  // Eq. 5: predicted covariance A Sigma A^T (+ transition noise eta I).
  KMat<T> s1 = a * d.asDiagonal() * a.transpose();
  s1.diagonal().array() += eta;
  Eigen::LLT<KMat<T>> llt(s1);
  if (llt.info() != Eigen::Success) return std::numeric_limits<T>::quiet_NaN();
  const KMat<T>& l = llt.matrixL().toDenseMatrix();
  const T logdet_s1 = T(2) * l.diagonal().array().log().sum();
  const KVec<T> inv_s2 = (T(-2) * log_s2.array()).exp().matrix();
  const KVec<T> diff = m1 - m2;
  const T tr = (inv_s2.array() * s1.diagonal().array()).sum();
  const T maha = (inv_s2.array() * diff.array().square()).sum();
  const T kl = T(0.5) * (tr + maha - T(k) + T(2) * log_s2.sum() - logdet_s1);
  if (grad) {
    // dKL/dS1 = 0.5 (S2^-1 - S1^-1) (symmetric).
    KMat<T> g = -llt.solve(KMat<T>::Identity(k, k));
    g.diagonal() += inv_s2;
    g *= T(0.5);
    grad->a = T(2) * g * a * d.asDiagonal();                  // d tr(G A D A^T) / dA
    grad->d = (a.transpose() * g * a).diagonal();             // d / d diag(D)
    grad->m1 = (inv_s2.array() * diff.array()).matrix();      // S2^-1 (m1 - m2)
    grad->m2 = -grad->m1;
    grad->log_s2 = (T(1) - (s1.diagonal().array() + diff.array().square()) * inv_s2.array()).matrix();
  }
  return kl;
}

template <class T>
KMat<T> low_rank_a(const KVec<T>& u, const KVec<T>& v) {
  KMat<T> a = u * v.transpose();
  a.diagonal().array() += T(1);
  return a;
}

template float full_kl<float>(const KVec<float>&, const KMat<float>&, const KVec<float>&, float,
                              const KVec<float>&, const KVec<float>&, FullKlGrad<float>*);
template double full_kl<double>(const KVec<double>&, const KMat<double>&, const KVec<double>&, double,
                                const KVec<double>&, const KVec<double>&, FullKlGrad<double>*);
template KMat<float> low_rank_a<float>(const KVec<float>&, const KVec<float>&);
template KMat<double> low_rank_a<double>(const KVec<double>&, const KVec<double>&);

}  // namespace lane::embedder
