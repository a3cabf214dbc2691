// Layers with forward and hand-written backward passes, templated on the scalar (float for use,
// double for gradient checks). A layer holds its parameters and their gradients; everything a
// backward pass needs from its forward pass lives in a caller-owned Cache, so one network can be
// run on several batches (e.g. Q(h, a) and Q(h, pi(h))) before backward. forward() is const and
// may run concurrently with separate caches; backward() accumulates into the layer's gradients.
#pragma once

#include <memory>
#include <random>
#include <string>
#include <vector>

#include "core/nn/tensor.h"

namespace lane::nn {

// Per-call scratch of one layer (resized on first use, reused afterwards: no allocation in the
// hot path once shapes are fixed).
template <class T>
struct Cache {
  Mat<T> m0, m1;
  std::vector<Mat<T>> parts;  // per-thread partial sums
};

template <class T>
class Layer {
 public:
  virtual ~Layer() = default;
  virtual std::string kind() const = 0;
  virtual Eigen::Index in_size() const = 0;   // features per sample in
  virtual Eigen::Index out_size() const = 0;  // features per sample out
  // x: (in_size, B). Resizes y to (out_size, B). x must stay alive until backward().
  virtual void forward(CMap<T> x, Mat<T>& y, Cache<T>& c) const = 0;
  // dy: dL/dy. Accumulates dL/dparams; writes dL/dx into *dx when dx is non-null.
  virtual void backward(CMap<T> x, const Mat<T>& y, const Mat<T>& dy, Mat<T>* dx, Cache<T>& c) = 0;
  virtual ParamList<T> params() { return {}; }
  // Re-initializes parameters from rng (PyTorch's default: U(-1/sqrt(fan_in), 1/sqrt(fan_in))).
  virtual void init(std::mt19937& rng) {}
};

// y = W x + b.  W: (out, in), b: (out, 1).
template <class T>
class Linear : public Layer<T> {
 public:
  Linear(Eigen::Index in, Eigen::Index out, const std::string& name = "linear");
  std::string kind() const override { return "linear"; }
  Eigen::Index in_size() const override { return w_.value.cols(); }
  Eigen::Index out_size() const override { return w_.value.rows(); }
  void forward(CMap<T> x, Mat<T>& y, Cache<T>& c) const override;
  void backward(CMap<T> x, const Mat<T>& y, const Mat<T>& dy, Mat<T>* dx, Cache<T>& c) override;
  ParamList<T> params() override { return {&w_, &b_}; }
  void init(std::mt19937& rng) override;
  Param<T>& weight() { return w_; }
  Param<T>& bias() { return b_; }
  const Param<T>& weight() const { return w_; }
  const Param<T>& bias() const { return b_; }

 private:
  bool backward_weights_bf16(CMap<T> x, const Mat<T>& dy, Cache<T>& c);
  Param<T> w_, b_;
};

// Spatial geometry of an image batch. Samples are stored HWC (channels fastest), which makes the
// conv output of im2col + GEMM land directly in the next layer's layout.
struct ImageShape {
  int height = 0, width = 0, channels = 0;
  Eigen::Index size() const { return Eigen::Index(height) * width * channels; }
  bool operator==(const ImageShape& o) const {
    return height == o.height && width == o.width && channels == o.channels;
  }
};

enum class Padding { kValid, kSame };  // kSame: pad (k-1)/2 on each side (odd k)

// A Conv2d followed by a LayerNorm over each output pixel's channels (the policy encoder's
// ReLU(LayerNorm(conv)), paper 7.10), run as one pass over groups of samples: the LayerNorm
// reads each group's conv output, and in backward the conv reads the LayerNorm's input gradient,
// while it is still in cache, instead of the batch's whole tensor (15.7 MB at lift's first layer)
// going to memory and back between the two layers. Outputs, caches and gradients are those of
// the two layers run one after the other, to the bit (tests/nn/test_layers.cc); the LayerNorm's
// input gradient is not kept (backward_conv_layernorm writes only dx). They return false, doing
// nothing, when the pair does not qualify: not float, no direct conv kernel for the geometry,
// other channels, or (backward) a batch whose cut into threads would sum gamma's and beta's
// gradients over other pixel ranges than LayerNorm::backward does. Sequential calls them.
template <class T>
bool forward_conv_layernorm(const Layer<T>& conv, const Layer<T>& ln, CMap<T> x, Mat<T>& y_conv, Mat<T>& y_ln,
                            Cache<T>& c_ln);
template <class T>
bool backward_conv_layernorm(Layer<T>& conv, Layer<T>& ln, CMap<T> x, const Mat<T>& y_conv, const Mat<T>& y_ln,
                             const Mat<T>& dy, Mat<T>* dx, Cache<T>& c_conv, Cache<T>& c_ln);

// 2-D convolution (cross-correlation, as PyTorch) via im2col + GEMM.
// W: (out_channels, k*k*in_channels) with column index (ky*k + kx)*in_channels + c; b: (out, 1).
template <class T>
class Conv2d : public Layer<T> {
 public:
  Conv2d(ImageShape in, int out_channels, int kernel, int stride, Padding padding,
         const std::string& name = "conv");
  std::string kind() const override { return "conv2d"; }
  Eigen::Index in_size() const override { return in_.size(); }
  Eigen::Index out_size() const override { return out_.size(); }
  void forward(CMap<T> x, Mat<T>& y, Cache<T>& c) const override;
  void backward(CMap<T> x, const Mat<T>& y, const Mat<T>& dy, Mat<T>* dx, Cache<T>& c) override;
  ParamList<T> params() override { return {&w_, &b_}; }
  void init(std::mt19937& rng) override;
  ImageShape in_shape() const { return in_; }
  ImageShape out_shape() const { return out_; }
  Param<T>& weight() { return w_; }
  Param<T>& bias() { return b_; }
  const Param<T>& weight() const { return w_; }
  const Param<T>& bias() const { return b_; }

 private:
  // samples [b0, b1) only: col holds their patches from column 0; dx is sized for the batch
  void im2col(CMap<T> x, Mat<T>& col, Eigen::Index b0, Eigen::Index b1) const;
  // Fewest samples a thread's chunk takes (parallel_chunks); the fused pair cuts as the layer does.
  Eigen::Index min_chunk() const;
  template <class U>
  friend bool forward_conv_layernorm(const Layer<U>&, const Layer<U>&, CMap<U>, Mat<U>&, Mat<U>&, Cache<U>&);
  template <class U>
  friend bool backward_conv_layernorm(Layer<U>&, Layer<U>&, CMap<U>, const Mat<U>&, const Mat<U>&, const Mat<U>&,
                                      Mat<U>*, Cache<U>&, Cache<U>&);
  void col2im(const Mat<T>& col, Mat<T>& dx, Eigen::Index b0, Eigen::Index b1) const;
  ImageShape in_, out_;
  int k_, stride_, pad_;
  Param<T> w_, b_;
};

// LayerNorm over contiguous groups of `channels` features: channels == size normalizes over all
// features of a sample; channels == C on an HWC image normalizes each pixel over its channels.
// y = gamma * (x - mean) / sqrt(var + eps) + beta, gamma and beta of length `channels`.
// relu: y = max(0, that), the LayerNorm and the ReLU after it fused into one pass over the data
// (the conv encoders' ReLU(LayerNorm(conv)), paper 7.10); the same function as LayerNorm then
// Activation(kRelu), with the same parameters.
template <class T>
class LayerNorm : public Layer<T> {
 public:
  LayerNorm(Eigen::Index size, Eigen::Index channels, T eps = T(1e-5), const std::string& name = "ln",
            bool relu = false);
  explicit LayerNorm(Eigen::Index size) : LayerNorm(size, size) {}
  std::string kind() const override { return relu_ ? "layernorm_relu" : "layernorm"; }
  Eigen::Index in_size() const override { return size_; }
  Eigen::Index out_size() const override { return size_; }
  void forward(CMap<T> x, Mat<T>& y, Cache<T>& c) const override;
  void backward(CMap<T> x, const Mat<T>& y, const Mat<T>& dy, Mat<T>* dx, Cache<T>& c) override;
  ParamList<T> params() override { return {&gamma_, &beta_}; }
  void init(std::mt19937& rng) override;
  Param<T>& gamma() { return gamma_; }
  Param<T>& beta() { return beta_; }

 private:
  // Sizes y and the cache (the mean and 1/sqrt(var + eps) of each group) for input x.
  void prepare(CMap<T> x, Mat<T>& y, Cache<T>& c) const;
  // Groups [j0, j1) of the forward / backward pass; x, y, dy and dx point at group j0, the
  // cache holds every group. backward_groups adds dL/dgamma, dL/dbeta into dgamma, dbeta.
  void forward_groups(const T* x, T* y, Cache<T>& c, Eigen::Index j0, Eigen::Index j1) const;
  void backward_groups(const T* x, const T* y, const T* dy, T* dx, T* dgamma, T* dbeta, const Cache<T>& c,
                       Eigen::Index j0, Eigen::Index j1) const;
  // Fewest groups a thread's chunk takes (parallel_chunks); the fused pair cuts as the layer does.
  Eigen::Index min_chunk() const;
  template <class U>
  friend bool forward_conv_layernorm(const Layer<U>&, const Layer<U>&, CMap<U>, Mat<U>&, Mat<U>&, Cache<U>&);
  template <class U>
  friend bool backward_conv_layernorm(Layer<U>&, Layer<U>&, CMap<U>, const Mat<U>&, const Mat<U>&, const Mat<U>&,
                                      Mat<U>*, Cache<U>&, Cache<U>&);
  Eigen::Index size_, channels_;
  T eps_;
  bool relu_;
  Param<T> gamma_, beta_;
};

enum class Act { kNone, kRelu, kElu, kTanh };

// Elementwise activation: ReLU max(0,x); ELU x>0 ? x : exp(x)-1 (alpha 1); Tanh.
template <class T>
class Activation : public Layer<T> {
 public:
  Activation(Act act, Eigen::Index size) : act_(act), size_(size) {}
  std::string kind() const override;
  Eigen::Index in_size() const override { return size_; }
  Eigen::Index out_size() const override { return size_; }
  void forward(CMap<T> x, Mat<T>& y, Cache<T>& c) const override;
  void backward(CMap<T> x, const Mat<T>& y, const Mat<T>& dy, Mat<T>* dx, Cache<T>& c) override;

 private:
  Act act_;
  Eigen::Index size_;
};

// Flatten: an image batch is already stored (H*W*C, B), so this is the identity; it exists to make
// the change from image to feature vector explicit in a Sequential.
template <class T>
class Flatten : public Layer<T> {
 public:
  explicit Flatten(Eigen::Index size) : size_(size) {}
  std::string kind() const override { return "flatten"; }
  Eigen::Index in_size() const override { return size_; }
  Eigen::Index out_size() const override { return size_; }
  void forward(CMap<T> x, Mat<T>& y, Cache<T>&) const override { y = x; }
  void backward(CMap<T>, const Mat<T>&, const Mat<T>& dy, Mat<T>* dx, Cache<T>&) override {
    if (dx) *dx = dy;
  }

 private:
  Eigen::Index size_;
};

}  // namespace lane::nn
