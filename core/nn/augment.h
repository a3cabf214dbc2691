// Random-shift augmentation of DrQ (Kostrikov et al. 2020): pad each image by `pad` pixels with
// edge replication, then crop back to H x W at a random offset in [0, 2*pad]^2 per sample.
// Images are uint8 HWC, batch-major (B, H, W, C). Stateless; randomness from the passed engine.
#pragma once

#include <cstdint>
#include <random>

#include "core/nn/tensor.h"

namespace lane::nn {

// shifts: 2 per sample (sy, sx) in [0, 2*pad]; out(y, x) = in(clamp(y + sy - pad), clamp(x + sx - pad)).
void shift_images(const uint8_t* in, uint8_t* out, int batch, int height, int width, int channels, int pad,
                  const int* shifts);
// Draws the shifts from rng (uniform integers) and applies them. in and out must not overlap.
void random_shift(const uint8_t* in, uint8_t* out, int batch, int height, int width, int channels, int pad,
                  std::mt19937& rng);

// out(:, b) = in_b * scale + offset, for network input (e.g. scale 1/255, offset -0.5).
// Resizes out to (H*W*C, batch).
template <class T>
void images_to_batch(const uint8_t* in, int batch, Eigen::Index sample_size, T scale, T offset, Mat<T>& out);

}  // namespace lane::nn
