#include "core/nn/augment.h"
#include "core/nn/parallel.h"

#include <algorithm>
#include <cstring>
#include <vector>

namespace lane::nn {

void shift_images(const uint8_t* in, uint8_t* out, int batch, int height, int width, int channels, int pad,
                  const int* shifts) {
  const size_t row = size_t(width) * channels, img = row * height;
  parallel_chunks(batch, 8, [&](int, Eigen::Index b0, Eigen::Index b1) {
  for (int b = int(b0); b < int(b1); ++b) {
    const int sy = shifts[2 * b] - pad, sx = shifts[2 * b + 1] - pad;
    const uint8_t* src = in + img * b;
    uint8_t* dst = out + img * b;
    for (int y = 0; y < height; ++y) {
      const int iy = std::clamp(y + sy, 0, height - 1);
      const uint8_t* srow = src + row * iy;
      uint8_t* drow = dst + row * y;
      // interior columns are one contiguous copy; the replicated borders are filled pixel by pixel
      const int x_lo = std::clamp(-sx, 0, width), x_hi = std::clamp(width - sx, x_lo, width);
      for (int x = 0; x < x_lo; ++x) std::memcpy(drow + size_t(x) * channels, srow, channels);
      if (x_hi > x_lo)
        std::memcpy(drow + size_t(x_lo) * channels, srow + size_t(x_lo + sx) * channels,
                    size_t(x_hi - x_lo) * channels);
      for (int x = x_hi; x < width; ++x)
        std::memcpy(drow + size_t(x) * channels, srow + size_t(width - 1) * channels, channels);
    }
  }
  });
}

void random_shift(const uint8_t* in, uint8_t* out, int batch, int height, int width, int channels, int pad,
                  std::mt19937& rng) {
  std::vector<int> shifts(2 * size_t(batch));
  std::uniform_int_distribution<int> u(0, 2 * pad);
  for (auto& s : shifts) s = u(rng);
  shift_images(in, out, batch, height, width, channels, pad, shifts.data());
}

template <class T>
void images_to_batch(const uint8_t* in, int batch, Eigen::Index sample_size, T scale, T offset, Mat<T>& out) {
  out.resize(sample_size, batch);
  const Eigen::Index n = sample_size * batch;
  T* o = out.data();
  parallel_chunks(n, 1 << 16, [&](int, Eigen::Index b, Eigen::Index e) {
    for (Eigen::Index i = b; i < e; ++i) o[i] = T(in[i]) * scale + offset;
  });
}

template void images_to_batch<float>(const uint8_t*, int, Eigen::Index, float, float, Mat<float>&);
template void images_to_batch<double>(const uint8_t*, int, Eigen::Index, double, double, Mat<double>&);

}  // namespace lane::nn
