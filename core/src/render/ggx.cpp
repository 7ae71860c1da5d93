// GGX microfacet terms as in the paper's code; see ggx.h for the formulas.
#include "flashmat/render/ggx.h"

#include <cmath>

#include "flashmat/maps/svbrdf.h"

namespace flashmat::ggx {

at::Tensor distribution(const at::Tensor& n_dot_h, const at::Tensor& alpha) {
  at::Tensor a2 = alpha * alpha;
  at::Tensor denom = (n_dot_h * n_dot_h * (a2 - 1.0) + 1.0).clamp_min(0.001);
  return a2 / (M_PI * denom * denom);
}

at::Tensor smith_g1(const at::Tensor& n_dot_w, const at::Tensor& alpha) {
  at::Tensor k = alpha * 0.5;
  return 1.0 / (n_dot_w * (1.0 - k) + k).clamp_min(0.001);
}

at::Tensor fresnel(const at::Tensor& v_dot_h, const at::Tensor& specular) {
  at::Tensor exponent = (-5.55473 * v_dot_h - 6.98316) * v_dot_h;
  return specular + (1.0 - specular) * at::exp2(exponent);
}

at::Tensor reflectance_cosine(const at::Tensor& n, const at::Tensor& l, const at::Tensor& v,
                              const at::Tensor& diffuse, const at::Tensor& roughness,
                              const at::Tensor& specular) {
  at::Tensor h = l + v;
  h = unit_length(h, 1e-12);
  // Cosines clamped at zero: back-facing configurations contribute nothing.
  at::Tensor n_dot_h = (n * h).sum(1, true).clamp_min(0.0);
  at::Tensor n_dot_l = (n * l).sum(1, true).clamp_min(0.0);
  at::Tensor n_dot_v = (n * v).sum(1, true).clamp_min(0.0);
  at::Tensor v_dot_h = (v * h).sum(1, true).clamp_min(0.0);

  at::Tensor alpha = roughness.clamp_min(kMinRoughness).square();
  at::Tensor spec = fresnel(v_dot_h, specular) * smith_g1(n_dot_l, alpha) *
                    smith_g1(n_dot_v, alpha) * distribution(n_dot_h, alpha) * 0.25;
  at::Tensor diff = diffuse * (1.0 - specular) * M_1_PI;
  return (diff + spec) * n_dot_l;
}

}  // namespace flashmat::ggx
