// Renderer tests: hand-computed values, reciprocity, highlight placement, gradients.
#include <cmath>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "flashmat/base/error.h"
#include "flashmat/render/ggx.h"
#include "flashmat/render/render.h"

namespace flashmat {
namespace {

at::Tensor vec3(double x, double y, double z, at::ScalarType dtype = at::kFloat) {
  return at::tensor({x, y, z}, at::kDouble).to(dtype).view({1, 3});
}

// The whole BRDF, written out once more by hand in scalars, for one texel.
double hand_brdf_cos(double nx, double ny, double nz, const double l[3], const double v[3],
                     double diffuse, double rough, double spec) {
  double h[3] = {l[0] + v[0], l[1] + v[1], l[2] + v[2]};
  double hn = std::sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]);
  for (double& c : h) c /= hn;
  auto dot = [](const double* a, const double* b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  };
  double n[3] = {nx, ny, nz};
  double nh = std::max(0.0, dot(n, h)), nl = std::max(0.0, dot(n, l));
  double nv = std::max(0.0, dot(n, v)), vh = std::max(0.0, dot(v, h));
  double a = rough * rough, a2 = a * a, k = a / 2;
  double dd = std::max(0.001, nh * nh * (a2 - 1) + 1);
  double D = a2 / (M_PI * dd * dd);
  double G = 1 / std::max(0.001, nl * (1 - k) + k) / std::max(0.001, nv * (1 - k) + k);
  double F = spec + (1 - spec) * std::pow(2.0, (-5.55473 * vh - 6.98316) * vh);
  return (diffuse * (1 - spec) / M_PI + F * G * D / 4) * nl;
}

TEST(Ggx, DistributionMatchesHandValue) {
  // alpha = 0.25, n.h = 0.9: D = a^2 / (pi ((0.81)(a^2 - 1) + 1)^2).
  at::Tensor d = ggx::distribution(at::full({1}, 0.9), at::full({1}, 0.25));
  const double a2 = 0.0625, denom = 0.81 * (a2 - 1) + 1;
  EXPECT_NEAR(d.item<double>(), a2 / (M_PI * denom * denom), 1e-5);
}

TEST(Render, DirectionalValueAtPixelMatchesHandComputation) {
  Svbrdf maps = constant_svbrdf(1, 4, 4, 0.6, 0.4, 0.05, at::kDouble);
  // Tilt one texel's normal so that the test covers a non-trivial n.
  const double tn[3] = {0.2, -0.1, std::sqrt(1 - 0.05)};
  for (int c = 0; c < 3; ++c) maps.normal[0][c][1][2] = tn[c];
  const double l[3] = {0.3 / std::sqrt(1.34), 0.2 / std::sqrt(1.34), 1.1 / std::sqrt(1.34)};
  const double v[3] = {0.0, 0.0, 1.0};
  Light light{{Emitter::Kind::kDirectional, vec3(l[0], l[1], l[2], at::kDouble)},
              at::full({1, 1}, 2.0, at::kDouble)};
  Camera camera{Emitter::Kind::kDirectional, vec3(0, 0, 1, at::kDouble)};
  at::Tensor img = render(maps, light, camera);
  ASSERT_EQ(img.sizes(), (at::IntArrayRef{1, 3, 4, 4}));
  EXPECT_NEAR(img[0][0][1][2].item<double>(),
              2.0 * hand_brdf_cos(tn[0], tn[1], tn[2], l, v, 0.6, 0.4, 0.05), 1e-9);
  EXPECT_NEAR(img[0][1][0][0].item<double>(), 2.0 * hand_brdf_cos(0, 0, 1, l, v, 0.6, 0.4, 0.05),
              1e-9);
}

TEST(Render, PointLightFallsOffWithSquaredDistance) {
  Svbrdf maps = constant_svbrdf(1, 2, 2, 0.5, 0.7, 0.04, at::kDouble);
  // Texel (0, 0) is the plane point (-0.5, 0.5). Put the light 1.5 above it, camera overhead.
  Light light{{Emitter::Kind::kPoint, vec3(-0.5, 0.5, 1.5, at::kDouble)},
              at::full({1, 1}, 3.0, at::kDouble)};
  Camera camera{Emitter::Kind::kPoint, vec3(-0.5, 0.5, 4.0, at::kDouble)};
  at::Tensor img = render(maps, light, camera);
  const double l[3] = {0, 0, 1}, v[3] = {0, 0, 1};
  EXPECT_NEAR(img[0][0][0][0].item<double>(),
              3.0 / 2.25 * hand_brdf_cos(0, 0, 1, l, v, 0.5, 0.7, 0.04), 1e-9);
}

TEST(Render, PlaneGeometryMatchesTexelCentres) {
  at::Tensor p = plane_positions(2, 4, at::kDouble);
  EXPECT_DOUBLE_EQ(p[0][0][0][0].item<double>(), -0.75);  // x of the first column
  EXPECT_DOUBLE_EQ(p[0][1][0][0].item<double>(), 0.5);    // row 0 is the top (+y)
  EXPECT_DOUBLE_EQ(p[0][1][1][3].item<double>(), -0.5);
}

TEST(Render, BrdfIsReciprocal) {
  at::manual_seed(3);
  Svbrdf maps = constant_svbrdf(1, 8, 8, 0.3, 0.5, 0.04, at::kDouble);
  maps.normal = at::randn({1, 3, 8, 8}, at::kDouble) * 0.3;
  maps.normal.select(1, 2).add_(1.0);
  maps.normal = maps.normal / maps.normal.norm(2, 1, true);
  maps.diffuse = at::rand({1, 3, 8, 8}, at::kDouble);
  maps.roughness = at::rand({1, 1, 8, 8}, at::kDouble) * 0.9 + 0.1;
  maps.specular = at::rand({1, 3, 8, 8}, at::kDouble);
  at::Tensor a = vec3(0.4, -0.3, 1.0, at::kDouble), b = vec3(-0.2, 0.6, 0.8, at::kDouble);
  at::Tensor ones = at::ones({1, 1}, at::kDouble);
  using K = Emitter::Kind;
  // f(l, v) cos(n,l) / cos(n,l) == f(v, l) cos(n,v) / cos(n,v): compare after dividing by n.l.
  at::Tensor ab = render(maps, {{K::kDirectional, a}, ones}, {K::kDirectional, b});
  at::Tensor ba = render(maps, {{K::kDirectional, b}, ones}, {K::kDirectional, a});
  at::Tensor an = a / a.norm(), bn = b / b.norm();
  at::Tensor nl_a = (maps.normal * an.view({1, 3, 1, 1})).sum(1, true);
  at::Tensor nl_b = (maps.normal * bn.view({1, 3, 1, 1})).sum(1, true);
  // The diffuse term uses (1 - s) (not F), so the whole BRDF is reciprocal wherever both
  // directions are above the texel's horizon (below it the cosine clamps break symmetry).
  at::Tensor visible = (nl_a > 0.05).logical_and(nl_b > 0.05).expand_as(ab);
  ASSERT_GT(visible.sum().item<int64_t>(), 100);
  EXPECT_TRUE(at::allclose((ab / nl_a).masked_select(visible), (ba / nl_b).masked_select(visible),
                           1e-9, 1e-12));
}

TEST(Render, FlatGlossyHighlightSitsAtMirrorPoint) {
  const int n = 64;
  Svbrdf maps = constant_svbrdf(1, n, n, 0.05, 0.15, 0.04);
  // Light at (0.5, 0.25, 2) and camera at (-0.5, 0.25, 2): mirror point is (0, 0.25).
  Light light{{Emitter::Kind::kPoint, vec3(0.5, 0.25, 2.0)}, at::full({1, 1}, 10.0)};
  Camera camera{Emitter::Kind::kPoint, vec3(-0.5, 0.25, 2.0)};
  at::Tensor lum = render(maps, light, camera).sum(1).view({-1});
  const int64_t idx = lum.argmax().item<int64_t>();
  const int row = idx / n, col = idx % n;
  const double x = -1 + (2 * col + 1) / double(n), y = 1 - (2 * row + 1) / double(n);
  EXPECT_NEAR(x, 0.0, 2.0 / n + 1e-9);
  EXPECT_NEAR(y, 0.25, 2.0 / n + 1e-9);
}

TEST(FlashGeometry, WhiteLambertianUnderFlashRendersOne) {
  FlashGeometry g;
  EXPECT_NEAR(g.camera_distance(), 2.1445, 1e-4);
  Svbrdf maps = constant_svbrdf(1, 2, 2, 1.0, 1.0, 0.0, at::kDouble);
  // With specular 0 and roughness 1 the GGX lobe still adds a little; take a pure diffuse
  // check by zeroing it through the Fresnel term is impossible, so compare to the hand sum.
  at::Tensor img = render_flash(maps, g);
  const double d = g.camera_distance();
  const double px = 0.5, py = 0.5;  // texel (0, 1) centre is (0.5, 0.5)
  const double dist2 = px * px + py * py + d * d, inv = 1 / std::sqrt(dist2);
  const double w[3] = {-px * inv, -py * inv, d * inv};
  const double expected = g.flash_intensity() / dist2 * hand_brdf_cos(0, 0, 1, w, w, 1.0, 1.0, 0.0);
  EXPECT_NEAR(img[0][0][0][1].item<double>(), expected, 1e-9);
  EXPECT_NEAR(g.flash_intensity() / (M_PI * d * d), 1.0, 1e-12);
}

TEST(RenderFused, AgreesWithTensorPath) {
  at::manual_seed(11);
  // 17 texels a row: a full 16-lane vector step and a remainder.
  const int64_t b = 3, n = 17;
  Svbrdf maps = constant_svbrdf(b, n, n, 0.5, 0.5, 0.04);
  maps.normal = at::randn({b, 3, n, n}) * 0.3;
  maps.normal.select(1, 2).add_(1.0);
  maps.normal = maps.normal / maps.normal.norm(2, 1, true);
  maps.diffuse = at::rand({b, 3, n, n});
  maps.roughness = at::rand({b, 1, n, n});
  maps.specular = at::rand({b, 3, n, n});
  using K = Emitter::Kind;
  const std::vector<std::pair<Light, Camera>> scenes = {
      {{{K::kPoint, at::randn({b, 3}) + at::tensor({0.f, 0.f, 2.f})}, at::rand({b, 3}) * 5},
       {K::kPoint, at::randn({b, 3}) + at::tensor({0.f, 0.f, 2.f})}},
      {{{K::kDirectional, at::rand({b, 3}) + 0.1}, at::rand({b, 1})},
       {K::kDirectional, vec3(0.1, 0.2, 1.0)}},
      // Mixed kinds: each of the kernel's four compiled emitter combinations is checked.
      {{{K::kPoint, at::randn({b, 3}) + at::tensor({0.f, 0.f, 3.f})}, at::rand({b, 3}) * 5},
       {K::kDirectional, vec3(-0.2, 0.1, 1.0)}},
      {{{K::kDirectional, vec3(0.3, -0.1, 1.0)}, at::rand({b, 3})},
       {K::kPoint, at::randn({b, 3}) + at::tensor({0.f, 0.f, 2.5f})}},
      // Grazing and opposite: v.h near 0, where the Fresnel weight is largest.
      {{{K::kDirectional, vec3(0.9, 0.1, 0.2)}, at::rand({b, 3}) * 5},
       {K::kDirectional, vec3(-0.9, 0.05, 0.25)}},
  };
  for (const auto& [light, camera] : scenes) {
    // Forward values, then gradients of a non-linear scalar for every map.
    Svbrdf a = maps, b2 = maps;
    for (Svbrdf* m : {&a, &b2}) {
      for (at::Tensor* t : {&m->normal, &m->diffuse, &m->roughness, &m->specular}) {
        *t = t->clone().requires_grad_(true);
      }
    }
    at::Tensor fused = render(a, light, camera);
    at::Tensor reference = render_tensor_ops(b2, light, camera);
    // Values against the tensor path in double: float rounding (FMA contraction, the sharp
    // GGX lobe of the low-roughness texels) reaches ~2e-4 relative, in either float path.
    {
      at::NoGradGuard no_grad;
      auto f64 = [](const at::Tensor& t) { return t.to(at::kDouble); };
      const Svbrdf exact_maps{f64(maps.normal), f64(maps.diffuse), f64(maps.roughness),
                              f64(maps.specular)};
      const Light exact_light{{light.emitter.kind, f64(light.emitter.where)}, f64(light.intensity)};
      const at::Tensor exact =
          render_tensor_ops(exact_maps, exact_light, {camera.kind, f64(camera.where)});
      EXPECT_TRUE(at::allclose(f64(fused), exact, 5e-4, 1e-5))
          << (f64(fused) - exact).abs().max().item<double>();
      EXPECT_TRUE(at::allclose(f64(reference), exact, 5e-4, 1e-5));
    }
    (fused + 0.01).log().sum().backward();
    (reference + 0.01).log().sum().backward();
    const char* names[] = {"normal", "diffuse", "roughness", "specular"};
    at::Tensor* ga[] = {&a.normal, &a.diffuse, &a.roughness, &a.specular};
    at::Tensor* gb[] = {&b2.normal, &b2.diffuse, &b2.roughness, &b2.specular};
    for (int k = 0; k < 4; ++k) {
      at::Tensor x = ga[k]->grad(), y = gb[k]->grad();
      const double scale = y.abs().max().item<double>();
      EXPECT_LT((x - y).abs().max().item<double>(), 1e-3 * scale + 1e-4)
          << names[k] << ": max |grad| " << scale;
    }
  }
}

TEST(Render, RejectsMalformedEmitter) {
  Svbrdf maps = constant_svbrdf(1, 2, 2, 0.5, 0.5, 0.04);
  Light light{{Emitter::Kind::kPoint, at::zeros({1, 2})}, at::ones({1, 1})};
  EXPECT_THROW(render(maps, light, FlashGeometry{}.camera(1, at::kFloat)), Error);
}

TEST(Render, GradientsMatchFiniteDifferencesForEveryMap) {
  at::manual_seed(7);
  const int n = 3;
  auto leaf = [](at::Tensor t) { return t.set_requires_grad(true); };
  at::Tensor normal = at::randn({1, 3, n, n}, at::kDouble) * 0.2;
  normal.select(1, 2).add_(1.0);
  normal = leaf(normal / normal.norm(2, 1, true));
  at::Tensor diffuse = leaf(at::rand({1, 3, n, n}, at::kDouble));
  at::Tensor rough = leaf(at::rand({1, 1, n, n}, at::kDouble) * 0.6 + 0.3);
  at::Tensor spec = leaf(at::rand({1, 3, n, n}, at::kDouble) * 0.5);
  Light light{{Emitter::Kind::kPoint, vec3(0.3, -0.2, 1.5, at::kDouble)},
              at::full({1, 1}, 5.0, at::kDouble)};
  Camera camera{Emitter::Kind::kPoint, vec3(-0.1, 0.2, 2.0, at::kDouble)};
  // Analytic gradients from the fused backward kernel, numeric ones from the fused forward;
  // the tensor-ops path is compared with both in RenderFused.AgreesWithTensorPath.
  auto f = [&](const at::Tensor& nm, const at::Tensor& d, const at::Tensor& r,
               const at::Tensor& s) {
    return render({nm, d, r, s}, light, camera).log1p().sum();
  };
  f(normal, diffuse, rough, spec).backward();
  const double eps = 1e-6;
  at::NoGradGuard no_grad;
  std::vector<at::Tensor> inputs = {normal, diffuse, rough, spec};
  for (size_t which = 0; which < inputs.size(); ++which) {
    at::Tensor grad = inputs[which].grad();
    ASSERT_TRUE(grad.defined()) << "map " << which;
    EXPECT_TRUE(at::isfinite(grad).all().item<bool>()) << "map " << which;
    EXPECT_GT(grad.abs().sum().item<double>(), 0.0) << "map " << which;
    at::Tensor flat = inputs[which].detach().reshape({-1});
    for (int64_t i = 0; i < flat.numel(); i += 2) {
      std::vector<at::Tensor> plus, minus;
      for (size_t k = 0; k < inputs.size(); ++k) {
        plus.push_back(inputs[k].detach().clone());
        minus.push_back(inputs[k].detach().clone());
      }
      plus[which].view({-1})[i] += eps;
      minus[which].view({-1})[i] -= eps;
      const double numeric =
          (f(plus[0], plus[1], plus[2], plus[3]) - f(minus[0], minus[1], minus[2], minus[3]))
              .item<double>() /
          (2 * eps);
      EXPECT_NEAR(grad.reshape({-1})[i].item<double>(), numeric, 1e-5 * (1 + std::abs(numeric)))
          << "map " << which << " element " << i;
    }
  }
}

}  // namespace
}  // namespace flashmat
