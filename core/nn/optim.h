// Optimizers and parameter-set operations: Adam (Kingma & Ba 2015, with bias correction, as
// torch.optim.Adam) with optional global-norm gradient clipping, Polyak averaging of a target set,
// copy between sets, and the thread count of the numeric kernels. Adam owns its moment buffers and
// points at (does not own) the parameters; not thread-safe.
#pragma once

#include "core/nn/tensor.h"

namespace lane::nn {

// Sets Eigen's and OpenMP's thread count (1 for actors, 2 for the learner).
void set_num_threads(int n);
int num_threads();

// sqrt(sum of squared gradients) over the set.
template <class T>
T grad_norm(const ParamList<T>& ps);

template <class T>
class Adam {
 public:
  struct Options {
    T lr = T(1e-3);
    T beta1 = T(0.9);
    T beta2 = T(0.999);
    T eps = T(1e-8);
    T clip_norm = T(0);  // > 0: scale gradients so their global norm is at most clip_norm
  };
  Adam(ParamList<T> params, Options opt);
  explicit Adam(ParamList<T> params) : Adam(std::move(params), Options()) {}

  // One step from the accumulated gradients:
  //   m = b1 m + (1-b1) g;  v = b2 v + (1-b2) g^2;  p -= lr * (m / (1-b1^t)) / (sqrt(v / (1-b2^t)) + eps).
  // With zero_grad the gradients are cleared in the same pass (saves a sweep over memory).
  void step(bool zero_grad = false);
  void zero_grad() { lane::nn::zero_grad(params_); }
  int64_t steps() const { return t_; }
  T last_grad_norm() const { return last_norm_; }  // before clipping; computed only when clipping
  Options& options() { return opt_; }
  const ParamList<T>& params() const { return params_; }
  // Moment tensors ("<param>.adam_m", "<param>.adam_v", in parameter order) for checkpoints:
  // serialize_params(adam.state()) and back, with set_steps() for the bias correction.
  ParamList<T> state();
  void set_steps(int64_t t) { t_ = t; }

 private:
  ParamList<T> params_;
  Options opt_;
  std::vector<Param<T>> m_, v_;
  int64_t t_ = 0;
  T last_norm_ = T(0);
};

// target = (1 - tau) * target + tau * source (SAC target networks). Throws ShapeError on mismatch.
template <class T>
void polyak_update(const ParamList<T>& target, const ParamList<T>& source, T tau);

// target = source, value by value. Throws ShapeError on mismatch.
template <class T>
void copy_params(const ParamList<T>& target, const ParamList<T>& source);

extern template class Adam<float>;
extern template class Adam<double>;

}  // namespace lane::nn
