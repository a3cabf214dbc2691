#include "core/nn/losses.h"

#include <cmath>

namespace lane::nn {

namespace {
template <class T>
void same_shape(const char* what, const Mat<T>& a, const Mat<T>& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols())
    throw ShapeError(std::string(what) + ": shapes " + std::to_string(a.rows()) + "x" + std::to_string(a.cols()) +
                     " and " + std::to_string(b.rows()) + "x" + std::to_string(b.cols()) + " differ");
}
template <class T>
constexpr T kHalfLog2Pi = T(0.91893853320467274178);
}  // namespace

template <class T>
T mse(const Mat<T>& pred, const Mat<T>& target, Mat<T>* dpred) {
  same_shape("mse", pred, target);
  const T n = T(pred.size());
  if (dpred) *dpred = (T(2) / n) * (pred - target);
  return (pred - target).squaredNorm() / n;
}

template <class T>
void gaussian_log_prob(const Mat<T>& x, const Mat<T>& mu, const Mat<T>& log_std, Mat<T>& logp) {
  same_shape("gaussian_log_prob", x, mu);
  same_shape("gaussian_log_prob", x, log_std);
  const auto z = (x - mu).array() * (-log_std.array()).exp();
  logp = (T(-0.5) * z.square() - log_std.array() - kHalfLog2Pi<T>).matrix().colwise().sum();
}

template <class T>
void gaussian_log_prob_backward(const Mat<T>& x, const Mat<T>& mu, const Mat<T>& log_std, const Mat<T>& dlogp,
                                Mat<T>* dx, Mat<T>* dmu, Mat<T>* dlog_std) {
  const Mat<T> inv_s = (-log_std.array()).exp().matrix();
  const Mat<T> z = ((x - mu).array() * inv_s.array()).matrix();
  const auto g = dlogp.row(0).array();
  // d/dx = -z / s, d/dmu = z / s, d/dlog_s = z^2 - 1
  const Mat<T> dmu_v = ((z.array() * inv_s.array()).rowwise() * g).matrix();
  if (dx) *dx = -dmu_v;
  if (dmu) *dmu = dmu_v;
  if (dlog_std) *dlog_std = ((z.array().square() - T(1)).rowwise() * g).matrix();
}

template <class T>
void kl_diag_gaussian(const Mat<T>& mu1, const Mat<T>& log_std1, const Mat<T>& mu2, const Mat<T>& log_std2,
                      Mat<T>& kl) {
  same_shape("kl_diag_gaussian", mu1, log_std1);
  same_shape("kl_diag_gaussian", mu1, mu2);
  same_shape("kl_diag_gaussian", mu1, log_std2);
  const auto inv_var2 = (T(-2) * log_std2.array()).exp();
  const auto var1 = (T(2) * log_std1.array()).exp();
  kl = (log_std2.array() - log_std1.array() + T(0.5) * (var1 + (mu1 - mu2).array().square()) * inv_var2 - T(0.5))
           .matrix()
           .colwise()
           .sum();
}

template <class T>
void kl_diag_gaussian_backward(const Mat<T>& mu1, const Mat<T>& log_std1, const Mat<T>& mu2,
                               const Mat<T>& log_std2, const Mat<T>& dkl, Mat<T>* dmu1, Mat<T>* dlog_std1,
                               Mat<T>* dmu2, Mat<T>* dlog_std2) {
  const Mat<T> inv_var2 = (T(-2) * log_std2.array()).exp().matrix();
  const Mat<T> var1 = (T(2) * log_std1.array()).exp().matrix();
  const Mat<T> diff = mu1 - mu2;
  const auto g = dkl.row(0).array();
  const Mat<T> dm = ((diff.array() * inv_var2.array()).rowwise() * g).matrix();
  if (dmu1) *dmu1 = dm;
  if (dmu2) *dmu2 = -dm;
  // d/dlog_s1 = -1 + s1^2 / s2^2 ; d/dlog_s2 = 1 - (s1^2 + diff^2) / s2^2
  if (dlog_std1) *dlog_std1 = ((var1.array() * inv_var2.array() - T(1)).rowwise() * g).matrix();
  if (dlog_std2)
    *dlog_std2 = ((T(1) - (var1.array() + diff.array().square()) * inv_var2.array()).rowwise() * g).matrix();
}

template <class T>
void TanhGaussian<T>::sample(const Mat<T>& out, std::mt19937& rng, Mat<T>& action, Mat<T>& log_prob,
                             Cache& c) const {
  std::normal_distribution<double> n01(0.0, 1.0);
  c.eps.resize(a_, out.cols());
  for (Eigen::Index i = 0; i < c.eps.size(); ++i) c.eps.data()[i] = T(n01(rng));
  forward(out, action, log_prob, c);
}

template <class T>
void TanhGaussian<T>::sample_with(const Mat<T>& out, const Mat<T>& eps, Mat<T>& action, Mat<T>& log_prob,
                                  Cache& c) const {
  if (eps.rows() != a_ || eps.cols() != out.cols()) throw ShapeError("TanhGaussian: eps shape");
  c.eps = eps;
  forward(out, action, log_prob, c);
}

// With c.eps set: no allocation once the cache has its shapes (actor hot path).
template <class T>
void TanhGaussian<T>::forward(const Mat<T>& out, Mat<T>& action, Mat<T>& log_prob, Cache& c) const {
  if (out.rows() != 2 * a_) throw ShapeError("TanhGaussian: head output must have 2*action_dim rows");
  c.tanh_raw = out.bottomRows(a_).array().tanh();
  c.log_std = (lo_ + T(0.5) * (hi_ - lo_) * (c.tanh_raw.array() + T(1))).matrix();
  c.u = out.topRows(a_) + (c.log_std.array().exp() * c.eps.array()).matrix();
  c.action = c.u.array().tanh();
  action = c.action;
  // log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)), stable for large |u|.
  const auto m2u = -T(2) * c.u.array();
  const auto sp = (m2u > T(20)).select(m2u, m2u.exp().log1p());
  const auto log_det = T(2) * (T(std::log(2.0)) - c.u.array() - sp);
  log_prob = (T(-0.5) * c.eps.array().square() - c.log_std.array() - kHalfLog2Pi<T> - log_det)
                 .matrix()
                 .colwise()
                 .sum();
}

template <class T>
void TanhGaussian<T>::mean(const Mat<T>& out, Mat<T>& action) const {
  if (out.rows() != 2 * a_) throw ShapeError("TanhGaussian: head output must have 2*action_dim rows");
  action = out.topRows(a_).array().tanh();
}

template <class T>
void TanhGaussian<T>::backward(const Mat<T>& daction, const Mat<T>& dlog_prob, const Cache& c, Mat<T>& dout) const {
  const Eigen::Index B = c.action.cols();
  if (daction.rows() != a_ || daction.cols() != B || dlog_prob.rows() != 1 || dlog_prob.cols() != B)
    throw ShapeError("TanhGaussian::backward: gradient shapes");
  const auto a = c.action.array();
  const auto gl = dlog_prob.row(0).array();
  // dL/du = dL/da (1 - a^2) + dL/dlogp * 2a   (d/du of -log(1 - tanh(u)^2) is 2 tanh(u))
  const Mat<T> du = (daction.array() * (T(1) - a.square()) + (T(2) * a).rowwise() * gl).matrix();
  dout.resize(2 * a_, B);
  dout.topRows(a_) = du;
  // dL/dlog_std = dL/du * std * eps - dL/dlogp ; dlog_std/draw = (hi - lo)/2 (1 - tanh(raw)^2)
  const Mat<T> dls = (du.array() * c.log_std.array().exp() * c.eps.array()).rowwise() - gl;
  dout.bottomRows(a_) = (dls.array() * (T(0.5) * (hi_ - lo_)) * (T(1) - c.tanh_raw.array().square())).matrix();
}

template float mse<float>(const Matf&, const Matf&, Matf*);
template double mse<double>(const Matd&, const Matd&, Matd*);
#define LANE_NN_INST(T)                                                                                         \
  template void gaussian_log_prob<T>(const Mat<T>&, const Mat<T>&, const Mat<T>&, Mat<T>&);                    \
  template void gaussian_log_prob_backward<T>(const Mat<T>&, const Mat<T>&, const Mat<T>&, const Mat<T>&,      \
                                              Mat<T>*, Mat<T>*, Mat<T>*);                                      \
  template void kl_diag_gaussian<T>(const Mat<T>&, const Mat<T>&, const Mat<T>&, const Mat<T>&, Mat<T>&);      \
  template void kl_diag_gaussian_backward<T>(const Mat<T>&, const Mat<T>&, const Mat<T>&, const Mat<T>&,       \
                                             const Mat<T>&, Mat<T>*, Mat<T>*, Mat<T>*, Mat<T>*);               \
  template class TanhGaussian<T>;
LANE_NN_INST(float)
LANE_NN_INST(double)
#undef LANE_NN_INST

}  // namespace lane::nn
