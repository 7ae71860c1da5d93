// The refine module's one image filter, shared by the refinement and the upsampling.
#pragma once

#include <ATen/ATen.h>

namespace flashmat::detail {

// Separable Gaussian blur of [B,C,H,W] (radius ceil(3 sigma), at least 1), edges replicated.
// Computed in float on the CPU and returned in x's options; no gradient flows through it.
at::Tensor gaussian_blur(const at::Tensor& x, double sigma);

}  // namespace flashmat::detail
