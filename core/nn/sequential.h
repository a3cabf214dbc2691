// Sequential: a chain of layers with one caller-owned Workspace per call site (activations and
// caches of one forward pass, kept for its backward pass). Builders for the MLPs and the
// DrQ/LaNE conv encoder. The Sequential owns its layers; not thread-safe for backward, forward
// is const and safe to run concurrently with distinct Workspaces.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/nn/layers.h"

namespace lane::nn {

template <class T>
class Sequential {
 public:
  // Everything one forward pass leaves for its backward pass; reuse it across steps.
  struct Workspace {
    const T* in_data = nullptr;
    Eigen::Index in_rows = 0, in_cols = 0;
    std::vector<Mat<T>> out;   // out[i] = output of layer i
    std::vector<Mat<T>> grad;  // grad[i] = dL/d(input of layer i)
    std::vector<Cache<T>> cache;
    size_t first = 0;
  };

  explicit Sequential(std::string name = "net") : name_(std::move(name)) {}
  Sequential(Sequential&&) = default;
  Sequential& operator=(Sequential&&) = default;

  // Appends a layer; its in_size must equal the current out_size. Returns *this for chaining.
  Sequential& add(std::unique_ptr<Layer<T>> layer);
  template <class L, class... A>
  Sequential& emplace(A&&... args) {
    return add(std::make_unique<L>(std::forward<A>(args)...));
  }

  // x: (in_size, B) contiguous; must stay alive and unchanged until backward(ws). Returns ws's output.
  // first > 0: x is the input of layer `first` (the caller computed the layers before it).
  const Mat<T>& forward(CMap<T> x, Workspace& ws, size_t first = 0) const;
  const Mat<T>& forward(const Mat<T>& x, Workspace& ws, size_t first = 0) const { return forward(cmap(x), ws, first); }
  // From dL/d(output) of the forward pass recorded in ws: accumulates parameter gradients and,
  // when want_dx, returns dL/dx (owned by ws); else returns nullptr and skips that product.
  // `first` must be the forward pass's: dx is then dL/d(input of layer first).
  const Mat<T>* backward(const Mat<T>& dy, Workspace& ws, bool want_dx = false, size_t first = 0);

  ParamList<T> params();  // in layer order; names are "<net>.<index>.<layer>.<tensor>"
  void zero_grad() { lane::nn::zero_grad(params()); }
  void init(std::mt19937& rng);

  Eigen::Index in_size() const { return layers_.empty() ? 0 : layers_.front()->in_size(); }
  Eigen::Index out_size() const { return layers_.empty() ? 0 : layers_.back()->out_size(); }
  size_t size() const { return layers_.size(); }
  Layer<T>& layer(size_t i) { return *layers_[i]; }
  const Layer<T>& layer(size_t i) const { return *layers_[i]; }
  const std::string& name() const { return name_; }
  // One line per layer: kind and sizes.
  std::string describe() const;

 private:
  std::string name_;
  std::vector<std::unique_ptr<Layer<T>>> layers_;
  std::vector<ParamList<T>> layer_params_;
};

// in -> [hidden_i, (LayerNorm,) act]* -> out (no activation on the output). Names:
// "<name>.<i>.fc.weight", "<name>.<i>.ln.gamma" etc. layernorm: normalize every hidden layer
// before its activation (as RLPD's critics: bounds how far Q extrapolates off the data).
template <class T>
Sequential<T> make_mlp(const std::string& name, int in, const std::vector<int>& hidden, int out,
                       Act act = Act::kRelu, bool layernorm = false);

// The pixel encoder of DrQ/LaNE: convs (3x3, `filters` channels, given strides, valid padding,
// ReLU after each), flatten, then (when feature_dim > 0) Linear -> LayerNorm [-> tanh].
struct ConvEncoderSpec {
  ImageShape input{64, 64, 6};
  int filters = 32;
  int kernel = 3;
  std::vector<int> strides{2, 1, 1, 1};
  int feature_dim = 32;  // 0: stop after flatten
  bool layernorm = true;
  bool tanh = false;
};
template <class T>
Sequential<T> make_conv_encoder(const std::string& name, const ConvEncoderSpec& spec);

extern template class Sequential<float>;
extern template class Sequential<double>;

}  // namespace lane::nn
