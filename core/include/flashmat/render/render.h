// Differentiable rendering of SVBRDF maps over the material plane [-1,1]^2 (z = 0, normal +z).
// The loss, the synthetic photos and the preview renders all call `render`; the capture scene
// (a fronto-parallel phone camera with its flash) is `FlashGeometry`.
//
// A rendered image has one pixel per map texel: pixel (i, j) of an HxW map is the plane point
// x = -1 + (2j + 1) / W, y = 1 - (2i + 1) / H. A perspective camera whose field of view exactly
// covers the plane sees exactly this grid, so no resampling is needed. Output is linear
// radiance, not clipped; exposure, clipping and noise belong to the photo simulation.
#pragma once

#include <ATen/ATen.h>

#include "flashmat/base/capture_geometry.h"
#include "flashmat/maps/svbrdf.h"

namespace flashmat {

// A light or a camera: either at infinity (a unit direction towards it) or at a point.
struct Emitter {
  enum class Kind { kDirectional, kPoint };
  Kind kind = Kind::kPoint;
  at::Tensor where;  // [B,3]: unit direction towards it (directional) or position (point)
};

struct Light {
  Emitter emitter;
  // [B,3] or [B,1] radiant intensity. Point lights fall off as 1/d^2 from this value.
  at::Tensor intensity;
};

using Camera = Emitter;  // a camera only needs where it is looking from

// Plane positions of the texel centres: [1,3,H,W] (x, y, 0).
at::Tensor plane_positions(int64_t height, int64_t width, const at::TensorOptions& options);

// Unit vectors from every texel towards the emitter: [B,3,H,W]. For a point emitter also
// returns the squared distance [B,1,H,W] through `distance_sq` when non-null.
at::Tensor directions_to(const Emitter& emitter, int64_t height, int64_t width,
                         at::Tensor* distance_sq = nullptr);

// Radiance [B,3,H,W] reflected towards the camera: BRDF * cos * intensity (/ d^2 for points).
// Differentiable with respect to the maps. On CPU with float/double maps it runs fused kernels
// (forward and hand-derived backward); elsewhere it is `render_tensor_ops`.
at::Tensor render(const Svbrdf& maps, const Light& light, const Camera& camera);

// The same rendering written as plain tensor operations over ggx.h: any device and dtype,
// differentiable with respect to everything (lights and cameras included). Slower on CPU.
at::Tensor render_tensor_ops(const Svbrdf& maps, const Light& light, const Camera& camera);

// The capture scene: camera above the plane centre looking straight down with a field of view
// that just covers the plane, and the flash a small offset away in the camera's plane.
struct FlashGeometry {
  double fov_degrees = 50.0;  // full field of view of the square crop
  double flash_x = 0.0;       // flash offset from the lens, in plane units (plane is 2 wide)
  double flash_y = 0.0;
  // Flash intensity; the default makes a white Lambertian texel under the flash render 1.0.
  double intensity = -1.0;   // < 0 means "default"

  double camera_distance() const;  // 1 / tan(fov / 2): ~2.1445 for 50 degrees
  double flash_intensity() const;  // resolves the default
  Camera camera(int64_t batch, const at::TensorOptions& options) const;
  Light flash(int64_t batch, const at::TensorOptions& options) const;
};

// Render under the capture scene: what an ideal linear camera with the flash records.
at::Tensor render_flash(const Svbrdf& maps, const FlashGeometry& geometry = {});

}  // namespace flashmat
