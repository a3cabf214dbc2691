#include "core/nn/optim.h"

#include "core/nn/parallel.h"

#include <algorithm>
#include <cmath>


namespace lane::nn {

void set_num_threads(int n) { set_pool_threads(n); }

int num_threads() { return nn_threads(); }

template <class T>
T grad_norm(const ParamList<T>& ps) {
  double s = 0;
  for (auto* p : ps) s += double(p->grad.squaredNorm());
  return T(std::sqrt(s));
}

namespace {
template <class T>
void check_pair(const ParamList<T>& a, const ParamList<T>& b, const char* what) {
  if (a.size() != b.size())
    throw ShapeError(std::string(what) + ": " + std::to_string(a.size()) + " vs " + std::to_string(b.size()) +
                     " tensors");
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i]->value.rows() != b[i]->value.rows() || a[i]->value.cols() != b[i]->value.cols())
      throw ShapeError(std::string(what) + ": tensor " + std::to_string(i) + " '" + a[i]->name + "' is " +
                       std::to_string(a[i]->value.rows()) + "x" + std::to_string(a[i]->value.cols()) + ", '" +
                       b[i]->name + "' is " + std::to_string(b[i]->value.rows()) + "x" +
                       std::to_string(b[i]->value.cols()));
}
}  // namespace

template <class T>
Adam<T>::Adam(ParamList<T> params, Options opt) : params_(std::move(params)), opt_(opt) {
  m_.reserve(params_.size());
  v_.reserve(params_.size());
  for (auto* p : params_) {
    m_.emplace_back(p->name + ".adam_m", p->value.rows(), p->value.cols());
    v_.emplace_back(p->name + ".adam_v", p->value.rows(), p->value.cols());
  }
}

template <class T>
ParamList<T> Adam<T>::state() {
  ParamList<T> out;
  for (size_t k = 0; k < m_.size(); ++k) {
    out.push_back(&m_[k]);
    out.push_back(&v_[k]);
  }
  return out;
}

template <class T>
void Adam<T>::step(bool clear) {
  ++t_;
  T scale = T(1);
  if (opt_.clip_norm > T(0)) {
    last_norm_ = grad_norm(params_);
    if (last_norm_ > opt_.clip_norm) scale = opt_.clip_norm / (last_norm_ + T(1e-6));
  }
  const T b1 = opt_.beta1, b2 = opt_.beta2, eps = opt_.eps;
  const T bc1 = T(1) - T(std::pow(double(b1), double(t_)));
  const T bc2 = T(1) - T(std::pow(double(b2), double(t_)));
  const T step_size = opt_.lr / bc1;
  const T inv_sqrt_bc2 = T(1) / std::sqrt(bc2);
  for (size_t k = 0; k < params_.size(); ++k) {
    T* p = params_[k]->value.data();
    T* g = params_[k]->grad.data();
    T* m = m_[k].value.data();
    T* v = v_[k].value.data();
    const Eigen::Index n = params_[k]->value.size();
    // One fused pass over p, g, m, v (memory bound: the learner's sets hold millions of scalars).
    parallel_chunks(n, 1 << 16, [&](int, Eigen::Index b, Eigen::Index e) {
      // Eigen array ops (vectorized sqrt) over L1-sized blocks: four short passes on hot data
      for (Eigen::Index i = b; i < e; i += 2048) {
        const Eigen::Index len = std::min<Eigen::Index>(2048, e - i);
        Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>> pa(p + i, len), ga(g + i, len), ma(m + i, len), va(v + i, len);
        ma = b1 * ma + ((T(1) - b1) * scale) * ga;
        va = b2 * va + ((T(1) - b2) * scale * scale) * ga.square();
        pa -= step_size * ma / (va.sqrt() * inv_sqrt_bc2 + eps);
        if (clear) ga.setZero();
      }
    });
  }
}

template <class T>
void polyak_update(const ParamList<T>& target, const ParamList<T>& source, T tau) {
  check_pair(target, source, "polyak_update");
  for (size_t i = 0; i < target.size(); ++i)
    target[i]->value = (T(1) - tau) * target[i]->value + tau * source[i]->value;
}

template <class T>
void copy_params(const ParamList<T>& target, const ParamList<T>& source) {
  check_pair(target, source, "copy_params");
  for (size_t i = 0; i < target.size(); ++i) target[i]->value = source[i]->value;
}

template class Adam<float>;
template class Adam<double>;
template float grad_norm<float>(const ParamList<float>&);
template double grad_norm<double>(const ParamList<double>&);
template void polyak_update<float>(const ParamList<float>&, const ParamList<float>&, float);
template void polyak_update<double>(const ParamList<double>&, const ParamList<double>&, double);
template void copy_params<float>(const ParamList<float>&, const ParamList<float>&);
template void copy_params<double>(const ParamList<double>&, const ParamList<double>&);

}  // namespace lane::nn
