#include "gaussian.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace flashmat::detail {

at::Tensor gaussian_blur(const at::Tensor& x, double sigma) {
  const int64_t channels = x.size(1);
  const int64_t radius = std::max<int64_t>(1, int64_t(std::ceil(3 * sigma)));
  at::Tensor t = at::arange(-radius, radius + 1, x.options()).div(sigma).square().mul(-0.5).exp();
  t = t / t.sum();
  at::Tensor kx = t.view({1, 1, 1, -1}).expand({channels, 1, 1, 2 * radius + 1}).contiguous();
  at::Tensor ky = t.view({1, 1, -1, 1}).expand({channels, 1, 2 * radius + 1, 1}).contiguous();
  at::Tensor padded = at::replication_pad2d(x, {radius, radius, radius, radius});
  const std::vector<int64_t> one{1, 1}, zero{0, 0};
  at::Tensor h = at::conv2d(padded, kx, c10::nullopt, one, zero, one, channels);
  return at::conv2d(h, ky, c10::nullopt, one, zero, one, channels);
}

}  // namespace flashmat::detail
