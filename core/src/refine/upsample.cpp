// Photo-guided upsampling of the network's maps; see upsample.h.
#include "flashmat/refine/upsample.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "flashmat/base/error.h"
#include "flashmat/maps/map_io.h"  // luminance
#include "flashmat/render/render.h"
#include "gaussian.h"

namespace flashmat {
namespace {

using detail::gaussian_blur;

at::Tensor bicubic(const at::Tensor& x, int64_t height, int64_t width) {
  return at::upsample_bicubic2d(x, {height, width}, /*align_corners=*/false);
}

at::Tensor cpu_float(const at::Tensor& t) { return t.to(at::kCPU, at::kFloat).contiguous(); }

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

// Every map but the diffuse, bicubic (the guided upsampling makes its own diffuse).
Svbrdf upsample_bicubic_except_diffuse(const Svbrdf& maps, int64_t height, int64_t width) {
  return {unit_length(bicubic(maps.normal, height, width), 1e-6), at::Tensor(),
          bicubic(maps.roughness, height, width).clamp(0, 1),
          bicubic(maps.specular, height, width).clamp(0, 1)};
}

}  // namespace

Svbrdf upsample_bicubic(const Svbrdf& maps, int64_t height, int64_t width) {
  Svbrdf out = upsample_bicubic_except_diffuse(maps, height, width);
  out.diffuse = bicubic(maps.diffuse, height, width).clamp(0, 1);
  return out;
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
  Svbrdf out = upsample_bicubic_except_diffuse(low, height, width);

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
  const at::Tensor reduced = cpu_float(bicubic(lp, height, width));
  const at::Tensor reduced_blurred = cpu_float(bicubic(gaussian_blur(lp, blur), height, width));
  const at::Tensor fine_blurred = cpu_float(gaussian_blur(p, o.detail_sigma));
  const at::Tensor base = cpu_float(bicubic(gaussian_blur(low.diffuse, blur), height, width));
  const at::Tensor photo_f = cpu_float(p), share_f = cpu_float(share);
  at::Tensor diffuse = at::empty_like(base);
  const int64_t plane = height * width;
  const float* r_p = reduced.data_ptr<float>();
  const float* b_p = reduced_blurred.data_ptr<float>();
  const float* f_p = fine_blurred.data_ptr<float>();
  const float* base_p = base.data_ptr<float>();
  const float* photo_p = photo_f.data_ptr<float>();
  const float* share_p = share_f.data_ptr<float>();
  float* out_p = diffuse.data_ptr<float>();
  const float clip = float(o.clip_level), strength = float(o.detail_strength), dark = kDark;
  // One pass per texel for the detail and its application: at 2048 px each tensor op here
  // would allocate and fill a full-size temporary.
  at::parallel_for(0, plane, 4096, [&](int64_t i0, int64_t i1) {
    for (int64_t i = i0; i < i1; ++i) {
      const float brightest =
          std::max(photo_p[i], std::max(photo_p[plane + i], photo_p[2 * plane + i]));
      const float weight = brightest < clip ? share_p[i] : 0.0f;
      for (int64_t c = 0; c < 3; ++c) {
        const int64_t j = c * plane + i;
        const float r = std::max(r_p[j], 0.0f) + dark;
        const float mid = r / (std::max(b_p[j], 0.0f) + dark);
        const float fine = (f_p[j] + dark) / r;
        const float detail = std::clamp(
            (1 + weight * (mid - 1)) * (1 + weight * strength * (fine - 1)), 0.5f, 2.0f);
        out_p[j] = std::clamp(std::clamp(base_p[j], 0.0f, 1.0f) * detail, 0.0f, 1.0f);
      }
    }
  });
  out.diffuse = diffuse.to(low.diffuse.options());
  return out;
}

}  // namespace flashmat
