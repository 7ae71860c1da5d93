// Microfacet functions of the Cook-Torrance / GGX BRDF, on tensors of cosines, exactly as in
// the paper's code (docs/conventions.md). Pure functions, differentiable, any shape and device.
// The renderer evaluates maps with these; nothing else should re-implement them.
#pragma once

#include <ATen/ATen.h>

namespace flashmat::ggx {

constexpr double kMinRoughness = 0.001;

// GGX normal distribution D: alpha^2 / (pi * max(0.001, (n.h)^2 (alpha^2 - 1) + 1)^2).
at::Tensor distribution(const at::Tensor& n_dot_h, const at::Tensor& alpha);

// Schlick-GGX masking for one direction, already divided by n.w:
// 1 / max(0.001, n.w (1 - k) + k), with k = alpha / 2.
at::Tensor smith_g1(const at::Tensor& n_dot_w, const at::Tensor& alpha);

// Schlick Fresnel with the spherical-Gaussian exponent:
// s + (1 - s) 2^((-5.55473 v.h - 6.98316) v.h).
at::Tensor fresnel(const at::Tensor& v_dot_h, const at::Tensor& specular);

// Full BRDF times n.l for unit vectors n, l, v ([B,3,H,W] or broadcastable), returning
// [B,3,H,W]: (diffuse (1 - s) / pi + F G D / 4) * max(0, n.l).
at::Tensor reflectance_cosine(const at::Tensor& n, const at::Tensor& l, const at::Tensor& v,
                              const at::Tensor& diffuse, const at::Tensor& roughness,
                              const at::Tensor& specular);

}  // namespace flashmat::ggx
