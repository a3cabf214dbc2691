#include "embedder/decoder.h"

namespace lane::embedder {

namespace {
int coord_rows(const PixelGrid& g) { return g.views > 0 ? 2 + (g.views > 1 ? g.views : 0) : 0; }
}  // namespace

template <class T>
FeatureDecoder<T>::FeatureDecoder(int latent_dim, int feature_dim, const std::vector<int>& hidden, nn::Act act,
                                  const PixelGrid& grid)
    : latent_dim_(latent_dim),
      feature_dim_(feature_dim),
      grid_(grid),
      net_(nn::make_mlp<T>("dec", latent_dim + coord_rows(grid), hidden, grid.views > 0 ? grid.channels : feature_dim,
                           act)) {
  if (!broadcast()) return;
  if (grid.height <= 0 || grid.width <= 0 || grid.channels <= 0 || grid.dim() != feature_dim)
    throw nn::ShapeError("FeatureDecoder: broadcast grid does not match the feature size");
  background_ = nn::Param<T>("dec.background", feature_dim, 1);
  const int pixels = grid.views * grid.height * grid.width;
  coords_ = MatT::Zero(coord_rows(grid), pixels);
  auto axis = [](int i, int n) { return n > 1 ? T(-1) + T(2) * T(i) / T(n - 1) : T(0); };
  for (int v = 0, p = 0; v < grid.views; ++v)
    for (int y = 0; y < grid.height; ++y)
      for (int x = 0; x < grid.width; ++x, ++p) {
        coords_(0, p) = axis(x, grid.width);
        coords_(1, p) = axis(y, grid.height);
        if (grid.views > 1) coords_(2 + v, p) = T(1);
      }
}

template <class T>
nn::ParamList<T> FeatureDecoder<T>::params() {
  nn::ParamList<T> ps = net_.params();
  if (broadcast()) ps.push_back(&background_);
  return ps;
}

template <class T>
nn::Linear<T>& FeatureDecoder<T>::first_layer() {
  return static_cast<nn::Linear<T>&>(net_.layer(0));
}

template <class T>
const nn::Linear<T>& FeatureDecoder<T>::first_layer() const {
  return static_cast<const nn::Linear<T>&>(net_.layer(0));
}

// The first layer of the per-pixel net on [z_b; coords_p] is W_z z_b + (W_c coords_p + bias): one
// product per sample and one per pixel, summed, instead of a product per (sample, pixel).
template <class T>
void FeatureDecoder<T>::first_layer_terms(const MatT& z, Workspace& ws) const {
  const nn::Linear<T>& first = first_layer();
  const MatT& w = first.weight().value;
  ws.z = z;
  ws.hz.noalias() = w.leftCols(latent_dim_) * z;
  ws.hc.noalias() = w.rightCols(coords_.rows()) * coords_;
  ws.hc.colwise() += first.bias().value.col(0);
}

// Sample b's per-pixel net output (channels, pixels), owned by ws.
template <class T>
const typename FeatureDecoder<T>::MatT& FeatureDecoder<T>::pixel_net_forward(Eigen::Index b, Workspace& ws) const {
  ws.pre = ws.hc.colwise() + ws.hz.col(b);
  return net_.size() > 1 ? net_.forward(ws.pre, ws.net, 1) : ws.pre;
}

template <class T>
nn::CMap<T> FeatureDecoder<T>::forward(const MatT& z, Workspace& ws) const {
  if (z.rows() != latent_dim_) throw nn::ShapeError("FeatureDecoder: latent size mismatch");
  if (!broadcast()) return nn::cmap(net_.forward(z, ws.net));
  first_layer_terms(z, ws);
  ws.out.resize(feature_dim_, z.cols());
  for (Eigen::Index b = 0; b < z.cols(); ++b)
    ws.out.col(b) = nn::CMap<T>(pixel_net_forward(b, ws).data(), feature_dim_, 1) + background_.value;
  return nn::cmap(ws.out);
}

template <class T>
const typename FeatureDecoder<T>::MatT& FeatureDecoder<T>::backward(const MatT& dw, Workspace& ws) {
  if (!broadcast()) {
    ws.dz = *net_.backward(dw, ws.net, true);
    return ws.dz;
  }
  const Eigen::Index n = dw.cols(), pixels = coords_.cols(), k = latent_dim_;
  if (ws.z.cols() != n || dw.rows() != feature_dim_) throw nn::ShapeError("FeatureDecoder: backward without its forward");
  background_.grad += dw.rowwise().sum();
  MatT per_sample(ws.hz.rows(), n), per_pixel = MatT::Zero(ws.hz.rows(), pixels);
  for (Eigen::Index b = 0; b < n; ++b) {
    ws.dy = nn::CMap<T>(dw.col(b).data(), grid_.channels, pixels);
    const MatT* dpre = &ws.dy;
    if (net_.size() > 1) {
      pixel_net_forward(b, ws);  // the same sums as forward's, so the same activations
      dpre = net_.backward(ws.dy, ws.net, true, 1);
    }
    per_sample.col(b) = dpre->rowwise().sum();
    per_pixel += *dpre;
  }
  nn::Linear<T>& first = first_layer();
  first.weight().grad.leftCols(k).noalias() += per_sample * ws.z.transpose();
  first.weight().grad.rightCols(coords_.rows()).noalias() += per_pixel * coords_.transpose();
  first.bias().grad += per_pixel.rowwise().sum();
  ws.dz.noalias() = first.weight().value.leftCols(k).transpose() * per_sample;
  return ws.dz;
}

template class FeatureDecoder<float>;
template class FeatureDecoder<double>;

}  // namespace lane::embedder
