// Adam (Kingma & Ba 2015, bias-corrected, as torch.optim.Adam) whose moment buffers and step
// count can be saved and restored — what a learner checkpoint needs and nn::Adam does not expose
// yet (same update rule). Points at (does not own) its parameters; not thread-safe.
#pragma once

#include <cstdint>
#include <vector>

#include "core/nn/tensor.h"

namespace lane::learner {

class Adam {
 public:
  struct Options {
    float lr = 1e-3f, beta1 = 0.9f, beta2 = 0.999f, eps = 1e-8f;
  };
  Adam(nn::ParamList<float> params, Options o);
  // m = b1 m + (1-b1) g; v = b2 v + (1-b2) g^2; p -= lr m_hat / (sqrt(v_hat) + eps); grads zeroed.
  void step();
  void zero_grad() { nn::zero_grad(params_); }
  int64_t steps() const { return t_; }
  const nn::ParamList<float>& params() const { return params_; }
  // Moments and step count (nn serialization format, tensors "<param>.m" / "<param>.v" / "t").
  std::vector<uint8_t> save() const;
  // Throws nn::FormatError when the bytes do not match this optimizer's parameters.
  void load(const std::vector<uint8_t>& bytes);

 private:
  nn::ParamList<float> params_;
  Options o_;
  std::vector<nn::Matf> m_, v_;
  int64_t t_ = 0;
};

}  // namespace lane::learner
