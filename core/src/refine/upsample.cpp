// Photo-guided upsampling of the network's maps; see upsample.h.
#include "flashmat/upsample.h"

#include <cmath>
#include <string>

#include "flashmat/error.h"
#include "flashmat/map_io.h"  // luminance
#include "flashmat/render.h"
#include "gaussian.h"

namespace flashmat {
namespace {

using detail::gaussian_blur;

at::Tensor bicubic(const at::Tensor& x, int64_t height, int64_t width) {
  return at::upsample_bicubic2d(x, {height, width}, /*align_corners=*/false);
}

int64_t integer_factor(int64_t large, int64_t small) {
  if (small < 1 || large < small || large % small != 0) {
    throw Error(ErrorCode::kInvalidArgument,
                "upsampling needs an integer factor, got " + std::to_string(small) + " -> " +
                    std::to_string(large));
  }
  return large / small;
}

// How blurred the network's diffuse is against the photo it came from (both at the network's
// resolution): the candidate Gaussian under which the photo's luminance correlates best with
// the diffuse's, over the pixels where the diffuse makes most of the radiance.
double network_blur(const at::Tensor& diffuse, const at::Tensor& photo, const at::Tensor& share,
                    const UpsampleOptions& o) {
  const at::Tensor weight = (share > 0.5).to(at::kFloat);
  if (weight.sum().item<double>() < 16) return o.min_network_blur;
  const at::Tensor target = (luminance(diffuse) + 0.005).log();
  auto weighted_correlation = [&](const at::Tensor& x) {
    const double w = weight.sum().item<double>();
    const at::Tensor mx = (x * weight).sum() / w, my = (target * weight).sum() / w;
    const at::Tensor dx = (x - mx) * weight, dy = (target - my) * weight;
    return ((dx * dy).sum() / ((dx * dx).sum() * (dy * dy).sum()).sqrt().clamp_min(1e-12))
        .item<double>();
  };
  double best = o.min_network_blur, best_corr = -2;
  for (double sigma = o.min_network_blur; sigma <= o.max_network_blur + 1e-9; sigma *= 1.5) {
    const double c = weighted_correlation((luminance(gaussian_blur(photo, sigma)) + 0.005).log());
    if (c > best_corr) {
      best_corr = c;
      best = sigma;
    }
  }
  return best;
}

}  // namespace

Svbrdf upsample_bicubic(const Svbrdf& maps, int64_t height, int64_t width) {
  at::Tensor normal = bicubic(maps.normal, height, width);
  normal = normal / normal.norm(2, 1, /*keepdim=*/true).clamp_min(1e-6);
  return {normal, bicubic(maps.diffuse, height, width).clamp(0, 1),
          bicubic(maps.roughness, height, width).clamp(0, 1),
          bicubic(maps.specular, height, width).clamp(0, 1)};
}

at::Tensor reduce_photo(const at::Tensor& photo, int64_t height, int64_t width) {
  const int64_t fy = integer_factor(photo.size(2), height);
  const int64_t fx = integer_factor(photo.size(3), width);
  if (fx != fy) throw Error(ErrorCode::kInvalidArgument, "upsampling needs square pixels");
  return fx == 1 ? photo : at::avg_pool2d(photo, fx, fx);
}

Svbrdf upsample_maps(const Svbrdf& maps, const at::Tensor& photo, const UpsampleOptions& o) {
  maps.check();
  if (!photo.defined() || photo.dim() != 4 || photo.size(0) != 1 || photo.size(1) != 3 ||
      maps.batch() != 1) {
    throw Error(ErrorCode::kInvalidArgument, "upsampling takes one photo [1,3,H,W] and its maps");
  }
  const int64_t height = photo.size(2), width = photo.size(3);
  const at::Tensor low_photo = reduce_photo(photo, maps.height(), maps.width());
  if (height == maps.height()) return maps;
  at::NoGradGuard no_grad;
  const Svbrdf low = maps.to(at::kFloat);
  Svbrdf out = upsample_bicubic(low, height, width);

  // The diffuse's share of each pixel's radiance under the flash, at the network's resolution
  // (it varies slowly), then upsampled.
  const FlashGeometry geometry;
  at::Tensor zeros = at::zeros_like(low.diffuse);
  at::Tensor specular = render_flash({low.normal, zeros, low.roughness, low.specular}, geometry);
  at::Tensor total = render_flash(low, geometry);
  const at::Tensor share_low =
      (1 - specular.mean(1, true) / total.mean(1, true).clamp_min(1e-6)).clamp(0, 1);
  const at::Tensor share = bicubic(share_low, height, width).clamp(0, 1);

  constexpr double kDark = 0.005;  // keeps the ratio of black pixels finite
  const at::Tensor p = photo.to(at::kFloat);
  const at::Tensor lp = low_photo.to(at::kFloat);
  // The band the photo supplies starts at the network's own blur: the network's diffuse and
  // the reduced photo are both low-passed by it before the ratio is taken. Two bands: what
  // the network blurred away at its own resolution (the reduced photo over its blur), at full
  // strength; and what lies above its resolution (the photo over the reduced photo), at
  // detail_strength.
  const double blur = network_blur(low.diffuse, lp, share_low, o);
  const at::Tensor reduced = bicubic(lp, height, width).clamp_min(0) + kDark;
  const at::Tensor mid =
      reduced / (bicubic(gaussian_blur(lp, blur), height, width).clamp_min(0) + kDark);
  const at::Tensor fine = (gaussian_blur(p, o.detail_sigma) + kDark) / reduced;
  const at::Tensor unclipped = (p.amax(1, true) < o.clip_level).to(at::kFloat);
  const at::Tensor weight = share * unclipped;
  at::Tensor detail = (1 + weight * (mid - 1)) * (1 + weight * o.detail_strength * (fine - 1));
  detail = detail.clamp(0.5, 2.0);
  const at::Tensor base = gaussian_blur(low.diffuse, blur);
  out.diffuse = (bicubic(base, height, width).clamp(0, 1) * detail).clamp(0, 1);
  return out;
}

}  // namespace flashmat
