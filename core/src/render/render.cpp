// The differentiable renderer over the material plane; see render.h for the geometry.
#include "flashmat/render/render.h"

#include <cmath>

#include "flashmat/base/error.h"
#include "flashmat/render/ggx.h"
#include "render_fused.h"

namespace flashmat {

at::Tensor plane_positions(int64_t height, int64_t width, const at::TensorOptions& options) {
  at::Tensor xs = (at::arange(width, options) * 2.0 + 1.0) / double(width) - 1.0;
  at::Tensor ys = 1.0 - (at::arange(height, options) * 2.0 + 1.0) / double(height);
  at::Tensor x = xs.view({1, 1, 1, width}).expand({1, 1, height, width});
  at::Tensor y = ys.view({1, 1, height, 1}).expand({1, 1, height, width});
  return at::cat({x, y, at::zeros({1, 1, height, width}, options)}, 1);
}

at::Tensor directions_to(const Emitter& emitter, int64_t height, int64_t width,
                         at::Tensor* distance_sq) {
  const at::Tensor& where = emitter.where;
  if (!where.defined() || where.dim() != 2 || where.size(1) != 3) {
    throw Error(ErrorCode::kInvalidArgument, "emitter position/direction must be [B,3]");
  }
  at::Tensor w = where.view({-1, 3, 1, 1});
  if (emitter.kind == Emitter::Kind::kDirectional) {
    at::Tensor d = w / w.norm(2, 1, true).clamp_min(1e-12);
    if (distance_sq) *distance_sq = at::Tensor();
    return d.expand({where.size(0), 3, height, width});
  }
  at::Tensor offset = w - plane_positions(height, width, where.options());
  at::Tensor d2 = offset.square().sum(1, true);
  if (distance_sq) *distance_sq = d2;
  return offset * d2.rsqrt();
}

at::Tensor render(const Svbrdf& maps, const Light& light, const Camera& camera) {
  if (!light.emitter.where.defined() || light.emitter.where.dim() != 2 ||
      light.emitter.where.size(1) != 3 || !camera.where.defined() || camera.where.dim() != 2 ||
      camera.where.size(1) != 3) {
    throw Error(ErrorCode::kInvalidArgument, "light and camera positions must be [B,3]");
  }
  if (detail::can_render_fused(maps, light)) return detail::render_fused(maps, light, camera);
  return render_tensor_ops(maps, light, camera);
}

at::Tensor render_tensor_ops(const Svbrdf& maps, const Light& light, const Camera& camera) {
  const int64_t h = maps.height(), w = maps.width();
  at::Tensor light_dist_sq;
  at::Tensor l = directions_to(light.emitter, h, w, &light_dist_sq);
  at::Tensor v = directions_to(camera, h, w);
  at::Tensor radiance = ggx::reflectance_cosine(maps.normal, l, v, maps.diffuse, maps.roughness,
                                                maps.specular);
  at::Tensor intensity = light.intensity.view({light.intensity.size(0), -1, 1, 1});
  radiance = radiance * intensity;
  if (light_dist_sq.defined()) radiance = radiance / light_dist_sq;
  return radiance;
}

double FlashGeometry::camera_distance() const { return camera_distance_for_fov(fov_degrees); }

double FlashGeometry::flash_intensity() const {
  if (intensity >= 0) return intensity;
  // White Lambertian texel straight under the flash: (1/pi) * I / d^2 = 1  =>  I = pi d^2.
  return centre_lit_intensity(0, 0, camera_distance());
}

Camera FlashGeometry::camera(int64_t batch, const at::TensorOptions& options) const {
  at::Tensor pos = at::tensor({0.0, 0.0, camera_distance()}, options.dtype(at::kDouble))
                       .to(options)
                       .view({1, 3})
                       .expand({batch, 3})
                       .contiguous();
  return {Emitter::Kind::kPoint, pos};
}

Light FlashGeometry::flash(int64_t batch, const at::TensorOptions& options) const {
  at::Tensor pos = at::tensor({flash_x, flash_y, camera_distance()}, options.dtype(at::kDouble))
                       .to(options)
                       .view({1, 3})
                       .expand({batch, 3})
                       .contiguous();
  return {{Emitter::Kind::kPoint, pos}, at::full({batch, 1}, flash_intensity(), options)};
}

at::Tensor render_flash(const Svbrdf& maps, const FlashGeometry& geometry) {
  const at::TensorOptions options = maps.diffuse.options();
  return render(maps, geometry.flash(maps.batch(), options),
                geometry.camera(maps.batch(), options));
}

}  // namespace flashmat
