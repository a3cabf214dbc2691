// The embedding model's decoder D(z) -> w_hat (paper Eq. 7), in one of two shapes:
// - mlp: one MLP from z to all feature dims (the paper's; any features);
// - broadcast: for `pixels` features only, one small MLP shared by every pixel, applied to z
//   concatenated with that pixel's (x, y) coordinates and camera (a spatial broadcast decoder,
//   Watters et al. 2019), plus a learned per-feature background (the static scene: walls, table). Weight sharing over positions makes "where the object is" cheap to
//   decode from a few smooth latent coordinates, so far-apart states get latent distances that
//   grow with displacement instead of arbitrary ones (docs/EMBEDDER.md, point maze).
// Not thread-safe for backward; forward is const and safe with distinct Workspaces.
#pragma once

#include <random>
#include <vector>

#include "core/nn/nn.h"

namespace lane::embedder {

// Layout of `pixels` features: views x height x width x channels, channels fastest (HWC per view).
struct PixelGrid {
  int views = 0, height = 0, width = 0, channels = 3;
  int dim() const { return views * height * width * channels; }
};

template <class T>
class FeatureDecoder {
 public:
  using MatT = nn::Mat<T>;
  // broadcast: the per-pixel net runs one sample at a time (its activations, a few hundred KB,
  // stay in cache), and backward recomputes that sample's forward pass instead of keeping the
  // whole batch's activations (8 MB a layer at lift's 128 x 512 pixels): less memory traffic
  // than one pass per layer over the batch, for one more forward pass of the small net.
  struct Workspace {
    MatT z;       // broadcast: the input latents
    MatT hz, hc;  // broadcast: the first layer's per-sample (W_z z) and per-pixel (W_c coords + bias) terms
    MatT pre;     // broadcast: one sample's first-layer pre-activations, (width, pixels)
    MatT dy;      // broadcast: one sample's dL/d(net output), (channels, pixels)
    MatT out;     // broadcast: background + per-pixel net
    typename nn::Sequential<T>::Workspace net;
    MatT dz;
  };

  // grid.views == 0: mlp decoder to feature_dim; else broadcast onto grid (grid.dim() == feature_dim).
  FeatureDecoder(int latent_dim, int feature_dim, const std::vector<int>& hidden, nn::Act act, const PixelGrid& grid);
  void init(std::mt19937& rng) { net_.init(rng); }
  nn::ParamList<T> params();
  bool broadcast() const { return grid_.views > 0; }

  // z (latent_dim, B) -> w_hat (feature_dim, B), owned by ws.
  nn::CMap<T> forward(const MatT& z, Workspace& ws) const;
  // From dL/dw_hat of the forward pass in ws: accumulates parameter gradients, returns dL/dz.
  const MatT& backward(const MatT& dw, Workspace& ws);

 private:
  nn::Linear<T>& first_layer();
  const nn::Linear<T>& first_layer() const;
  void first_layer_terms(const MatT& z, Workspace& ws) const;
  const MatT& pixel_net_forward(Eigen::Index b, Workspace& ws) const;
  int latent_dim_, feature_dim_;
  PixelGrid grid_;
  nn::Sequential<T> net_;
  nn::Param<T> background_;  // broadcast: (feature_dim, 1), starts at 0
  MatT coords_;  // broadcast: (coords, pixels): x, y in [-1, 1], then a one-hot camera when views > 1
};

extern template class FeatureDecoder<float>;
extern template class FeatureDecoder<double>;

}  // namespace lane::embedder
