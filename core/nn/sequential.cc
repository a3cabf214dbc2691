#include "core/nn/sequential.h"

#include <sstream>

namespace lane::nn {

template <class T>
Sequential<T>& Sequential<T>::add(std::unique_ptr<Layer<T>> layer) {
  if (!layers_.empty() && layer->in_size() != out_size())
    throw ShapeError(name_ + ": layer " + std::to_string(layers_.size()) + " (" + layer->kind() + ") takes " +
                     std::to_string(layer->in_size()) + " features, previous gives " + std::to_string(out_size()));
  layer_params_.push_back(layer->params());
  layers_.push_back(std::move(layer));
  return *this;
}

template <class T>
const Mat<T>& Sequential<T>::forward(CMap<T> x, Workspace& ws, size_t first) const {
  if (layers_.empty()) throw ShapeError(name_ + ": empty network");
  if (first >= layers_.size()) throw ShapeError(name_ + ": no layer " + std::to_string(first) + " to start from");
  if (x.rows() != layers_[first]->in_size())
    throw ShapeError(name_ + ": input has " + std::to_string(x.rows()) + " features, expected " +
                     std::to_string(layers_[first]->in_size()));
  const size_t n = layers_.size();
  ws.out.resize(n);
  ws.grad.resize(n);
  ws.cache.resize(n);
  ws.in_data = x.data();
  ws.in_rows = x.rows();
  ws.in_cols = x.cols();
  ws.first = first;
  for (size_t i = first; i < n; ++i) {
    CMap<T> xi = i == first ? x : cmap(ws.out[i - 1]);
    if (i + 1 < n && forward_conv_layernorm(*layers_[i], *layers_[i + 1], xi, ws.out[i], ws.out[i + 1], ws.cache[i + 1])) {
      ++i;  // the pair ran as one pass (layers.h)
      continue;
    }
    layers_[i]->forward(xi, ws.out[i], ws.cache[i]);
  }
  return ws.out.back();
}

template <class T>
const Mat<T>* Sequential<T>::backward(const Mat<T>& dy, Workspace& ws, bool want_dx, size_t first) {
  const size_t n = layers_.size();
  if (ws.out.size() != n || ws.in_data == nullptr || ws.first != first)
    throw ShapeError(name_ + ": backward without its forward");
  if (dy.rows() != ws.out.back().rows() || dy.cols() != ws.out.back().cols())
    throw ShapeError(name_ + ": output gradient shape differs from output");
  const Mat<T>* g = &dy;
  for (size_t i = n; i-- > first;) {
    if (i > first) {  // layer i - 1 and i as one pass, when they are a conv + LayerNorm pair (layers.h)
      const size_t j = i - 1;
      CMap<T> xj = j == first ? CMap<T>(ws.in_data, ws.in_rows, ws.in_cols) : cmap(ws.out[j - 1]);
      Mat<T>* dx = (j > first || want_dx) ? &ws.grad[j] : nullptr;
      if (backward_conv_layernorm(*layers_[j], *layers_[i], xj, ws.out[j], ws.out[i], *g, dx, ws.cache[j],
                                  ws.cache[i])) {
        g = dx;
        i = j;
        continue;
      }
    }
    CMap<T> xi = i == first ? CMap<T>(ws.in_data, ws.in_rows, ws.in_cols) : cmap(ws.out[i - 1]);
    Mat<T>* dx = (i > first || want_dx) ? &ws.grad[i] : nullptr;
    layers_[i]->backward(xi, ws.out[i], *g, dx, ws.cache[i]);
    g = dx;
  }
  return want_dx ? &ws.grad[first] : nullptr;
}

template <class T>
ParamList<T> Sequential<T>::params() {
  ParamList<T> all;
  for (auto& lp : layer_params_) all.insert(all.end(), lp.begin(), lp.end());
  return all;
}

template <class T>
void Sequential<T>::init(std::mt19937& rng) {
  for (auto& l : layers_) l->init(rng);
}

template <class T>
std::string Sequential<T>::describe() const {
  std::ostringstream s;
  for (size_t i = 0; i < layers_.size(); ++i)
    s << name_ << "." << i << " " << layers_[i]->kind() << " " << layers_[i]->in_size() << " -> "
      << layers_[i]->out_size() << "\n";
  return s.str();
}

template <class T>
Sequential<T> make_mlp(const std::string& name, int in, const std::vector<int>& hidden, int out, Act act,
                       bool layernorm) {
  Sequential<T> net(name);
  int prev = in;
  int idx = 0;
  auto pfx = [&](int i) { return name + "." + std::to_string(i); };
  for (int h : hidden) {
    net.template emplace<Linear<T>>(prev, h, pfx(idx++) + ".fc");
    if (layernorm) net.template emplace<LayerNorm<T>>(h, h, T(1e-5), pfx(idx++) + ".ln");
    if (act != Act::kNone) {
      net.template emplace<Activation<T>>(act, h);
      idx++;
    }
    prev = h;
  }
  net.template emplace<Linear<T>>(prev, out, pfx(idx) + ".fc");
  return net;
}

template <class T>
Sequential<T> make_conv_encoder(const std::string& name, const ConvEncoderSpec& spec) {
  Sequential<T> net(name);
  ImageShape shape = spec.input;
  int idx = 0;
  auto pfx = [&](int i) { return name + "." + std::to_string(i); };
  for (int s : spec.strides) {
    auto conv = std::make_unique<Conv2d<T>>(shape, spec.filters, spec.kernel, s, Padding::kValid, pfx(idx++) + ".conv");
    shape = conv->out_shape();
    net.add(std::move(conv));
    net.template emplace<Activation<T>>(Act::kRelu, shape.size());
    idx++;
  }
  net.template emplace<Flatten<T>>(shape.size());
  idx++;
  if (spec.feature_dim > 0) {
    net.template emplace<Linear<T>>(shape.size(), spec.feature_dim, pfx(idx++) + ".fc");
    if (spec.layernorm) net.template emplace<LayerNorm<T>>(spec.feature_dim, spec.feature_dim, T(1e-5), pfx(idx++) + ".ln");
    if (spec.tanh) net.template emplace<Activation<T>>(Act::kTanh, spec.feature_dim);
  }
  return net;
}

template class Sequential<float>;
template class Sequential<double>;
template Sequential<float> make_mlp<float>(const std::string&, int, const std::vector<int>&, int, Act, bool);
template Sequential<double> make_mlp<double>(const std::string&, int, const std::vector<int>&, int, Act, bool);
template Sequential<float> make_conv_encoder<float>(const std::string&, const ConvEncoderSpec&);
template Sequential<double> make_conv_encoder<double>(const std::string&, const ConvEncoderSpec&);

}  // namespace lane::nn
