// Private to the render module: the fused CPU path of `render` (forward and backward kernels).
#pragma once

#include "flashmat/render/ggx.h"
#include "flashmat/render/render.h"

namespace flashmat::detail {

// True when `render` may take the fused path: CPU, float/double maps, no gradient wanted for
// the light or the camera.
bool can_render_fused(const Svbrdf& maps, const Light& light);
at::Tensor render_fused(const Svbrdf& maps, const Light& light, const Camera& camera);

}  // namespace flashmat::detail
