#include "gaussian.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace flashmat::detail {

at::Tensor gaussian_blur(const at::Tensor& x, double sigma) {
  const int64_t radius = std::max<int64_t>(1, int64_t(std::ceil(3 * sigma)));
  std::vector<float> taps(size_t(2 * radius + 1));
  double total = 0;
  for (int64_t k = -radius; k <= radius; ++k) total += std::exp(-0.5 * (k / sigma) * (k / sigma));
  for (int64_t k = -radius; k <= radius; ++k)
    taps[size_t(k + radius)] = float(std::exp(-0.5 * (k / sigma) * (k / sigma)) / total);

  // Two direct passes over rows: torch's grouped (depthwise) conv2d on CPU takes a slow
  // generic path, seconds at 2048 px.
  const at::Tensor in = x.detach().to(at::kCPU, at::kFloat).contiguous();
  const int64_t height = in.size(2), width = in.size(3), rows = in.size(0) * in.size(1) * height;
  at::Tensor across = at::empty_like(in), out = at::empty_like(in);
  const float* src = in.data_ptr<float>();
  float* mid = across.data_ptr<float>();
  float* dst = out.data_ptr<float>();
  const float* w = taps.data() + radius;  // w[k], k in [-radius, radius]
  auto clamp_index = [](int64_t i, int64_t n) { return std::clamp<int64_t>(i, 0, n - 1); };

  at::parallel_for(0, rows, 16, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const float* row = src + r * width;
      float* o = mid + r * width;
      for (int64_t c = 0; c < width; ++c) {
        float acc = 0;
        if (c >= radius && c + radius < width) {
          for (int64_t k = -radius; k <= radius; ++k) acc += w[k] * row[c + k];
        } else {
          for (int64_t k = -radius; k <= radius; ++k) acc += w[k] * row[clamp_index(c + k, width)];
        }
        o[c] = acc;
      }
    }
  });
  at::parallel_for(0, rows, 16, [&](int64_t r0, int64_t r1) {
    for (int64_t r = r0; r < r1; ++r) {
      const int64_t y = r % height;
      const float* plane = mid + (r - y) * width;
      float* o = dst + r * width;
      std::fill(o, o + width, 0.0f);
      for (int64_t k = -radius; k <= radius; ++k) {
        const float* row = plane + clamp_index(y + k, height) * width;
        const float wk = w[k];
        for (int64_t c = 0; c < width; ++c) o[c] += wk * row[c];
      }
    }
  });
  return out.to(x.options());
}

}  // namespace flashmat::detail
