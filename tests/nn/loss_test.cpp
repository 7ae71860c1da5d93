// The rendering loss and its cosine-weighted direction sampler.
#include <cmath>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "flashmat/base/error.h"
#include "flashmat/synth/synth.h"
#include "flashmat/train/loss.h"

namespace flashmat {
namespace {

// What the weighted extra terms add to training_loss: the difference from the same loss
// without them, over one diffuse configuration. The same scenes (the terms draw nothing), so
// the difference is the terms themselves.
at::Tensor added_terms(const Svbrdf& prediction, const Svbrdf& target,
                       void (*weigh)(RenderingLossOptions&)) {
  RenderingLossOptions plain;
  plain.diffuse_configs = 1;
  plain.specular_configs = 0;
  RenderingLossOptions weighted = plain;
  weigh(weighted);
  auto g1 = make_cpu_generator(3), g2 = make_cpu_generator(3);
  return training_loss(prediction, target, weighted, g1) -
         training_loss(prediction, target, plain, g2);
}

TEST(CosineHemisphere, DirectionsAreUnitAndAbove) {
  auto gen = make_cpu_generator(1);
  auto d = sample_cosine_hemisphere(10000, gen);
  ASSERT_EQ(d.sizes(), (std::vector<int64_t>{10000, 3}));
  EXPECT_LT((d.norm(2, 1) - 1).abs().max().item<double>(), 1e-5);
  const double min_z = std::sqrt(1 - kMaxHemisphereSinSq);
  EXPECT_GE(d.select(1, 2).min().item<double>(), min_z - 1e-6);
}

TEST(CosineHemisphere, MatchesTheCosineDensity) {
  // Chi-square of counts in (theta, phi) cells against the density cos(theta)/pi restricted to
  // sin^2(theta) <= kMaxHemisphereSinSq: a cell [t0,t1]x[p0,p1] has probability
  // (sin^2 t1 - sin^2 t0) / max * (p1 - p0) / (2 pi).
  constexpr int kTheta = 10, kPhi = 8, kN = 200000;
  auto gen = make_cpu_generator(12345);
  auto d = sample_cosine_hemisphere(kN, gen).to(at::kDouble);
  auto theta = d.select(1, 2).clamp(-1, 1).acos();
  auto phi = at::atan2(d.select(1, 1), d.select(1, 0)).add(2 * M_PI).fmod(2 * M_PI);
  const double theta_max = std::asin(std::sqrt(kMaxHemisphereSinSq));
  auto ti = (theta / theta_max * kTheta).floor().clamp(0, kTheta - 1).to(at::kLong);
  auto pi = (phi / (2 * M_PI) * kPhi).floor().clamp(0, kPhi - 1).to(at::kLong);
  auto counts = at::bincount(ti * kPhi + pi, {}, kTheta * kPhi).to(at::kDouble);
  double chi2 = 0;
  for (int i = 0; i < kTheta; ++i) {
    const double s0 = std::sin(theta_max * i / kTheta), s1 = std::sin(theta_max * (i + 1) / kTheta);
    const double p = (s1 * s1 - s0 * s0) / kMaxHemisphereSinSq / kPhi;
    for (int j = 0; j < kPhi; ++j) {
      const double expected = p * kN;
      const double diff = counts[i * kPhi + j].item<double>() - expected;
      chi2 += diff * diff / expected;
    }
  }
  // 79 degrees of freedom: the 0.1 % critical value is ~124; a uniform-area sampler gives
  // chi2 in the tens of thousands.
  EXPECT_LT(chi2, 124.0);
  EXPECT_GT(chi2, 30.0);  // suspiciously perfect agreement would mean a broken test

  // Mean cos(theta) of the cosine density is 2/3 (slightly less with the radius limit).
  EXPECT_NEAR(d.select(1, 2).mean().item<double>(), 2.0 / 3.0, 0.01);
}

TEST(LossScenes, FollowThePaperConfigurations) {
  constexpr int64_t kBatch = 2000;
  auto gen = make_cpu_generator(2);
  auto scenes = sample_loss_scenes(kBatch, {}, gen, at::kFloat);
  ASSERT_EQ(scenes.size(), 9u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(scenes[i].camera.kind, Emitter::Kind::kDirectional);
    EXPECT_EQ(scenes[i].light.emitter.kind, Emitter::Kind::kDirectional);
    EXPECT_NEAR(scenes[i].light.intensity.mean().item<double>(), M_PI, 1e-5);
  }
  std::vector<at::Tensor> log_distances;
  for (int i = 3; i < 9; ++i) {
    const auto& s = scenes[i];
    EXPECT_EQ(s.camera.kind, Emitter::Kind::kPoint);
    EXPECT_EQ(s.light.emitter.kind, Emitter::Kind::kPoint);
    auto c = s.camera.where.to(at::kDouble), l = s.light.emitter.where.to(at::kDouble);
    EXPECT_GT(c.select(1, 2).min().item<double>(), 0.0);
    EXPECT_GT(l.select(1, 2).min().item<double>(), 0.0);
    // Mirrored about the normal through one plane point p: (c - p) / c_z = -(l - p) / l_z in xy.
    auto cz = c.narrow(1, 2, 1), lz = l.narrow(1, 2, 1);
    auto p = (c.narrow(1, 0, 2) * lz + l.narrow(1, 0, 2) * cz) / (cz + lz);
    EXPECT_LE(p.abs().max().item<double>(), 1.0 + 1e-5);  // the shift is U(-1,1)^2
    EXPECT_GT(p.abs().max().item<double>(), 0.95);
    auto dc = at::cat({c.narrow(1, 0, 2) - p, cz}, 1).norm(2, 1);
    auto dl = at::cat({l.narrow(1, 0, 2) - p, lz}, 1).norm(2, 1);
    log_distances.push_back(dc.log());
    log_distances.push_back(dl.log());
    // Intensity pi d_l^2: a texel at p facing the light receives the same as a directional one.
    EXPECT_LT((s.light.intensity.squeeze(1).to(at::kDouble) / (dl.square() * M_PI) - 1)
                  .abs()
                  .max()
                  .item<double>(),
              1e-4);
    // The camera and light distances are independent.
    EXPECT_FALSE(dc.allclose(dl));
  }
  auto all = at::cat(log_distances);  // exp(N(0.5, 0.75)) distances
  EXPECT_NEAR(all.mean().item<double>(), 0.5, 0.03);
  EXPECT_NEAR(all.std().item<double>(), 0.75, 0.03);
  // Fresh per sample: the samples of a batch get different configurations.
  EXPECT_FALSE(scenes[0].camera.where[0].equal(scenes[0].camera.where[1]));
}

TEST(RenderingLoss, ZeroForIdenticalMapsAndPositiveOtherwise) {
  auto gen = make_cpu_generator(3);
  Svbrdf a = constant_svbrdf(2, 32, 32, 0.5, 0.4, 0.04);
  Svbrdf b = constant_svbrdf(2, 32, 32, 0.2, 0.7, 0.3);
  auto scenes = sample_loss_scenes(2, {}, gen, at::kFloat);
  EXPECT_EQ(rendering_loss(a, a, scenes).item<double>(), 0.0);
  EXPECT_GT(rendering_loss(a, b, scenes).item<double>(), 0.05);
  EXPECT_EQ(map_l1_loss(a, a).item<double>(), 0.0);
  // Map term: |0.5-0.2| on roughness + log ratios of the albedos.
  const double expected = 0.3 + std::abs(std::log(0.51 / 0.21)) + std::abs(std::log(0.05 / 0.31));
  EXPECT_NEAR(map_l1_loss(a, b).item<double>(), expected, 1e-5);
  auto renders = render_scenes(a, scenes);
  EXPECT_EQ(renders.sizes(), (std::vector<int64_t>{2, 9, 3, 32, 32}));
  EXPECT_TRUE(at::isfinite(renders).all().item<bool>());
}

TEST(RenderingLoss, GradientsFlowToThePrediction) {
  auto gen = make_cpu_generator(4);
  Svbrdf target = constant_svbrdf(1, 16, 16, 0.5, 0.4, 0.04);
  auto encoded = at::zeros({1, 9, 16, 16}).requires_grad_(true);
  RenderingLossOptions options;
  options.map_weight = 0.1;
  training_loss(decode_network(encoded.tanh()), target, options, gen).backward();
  ASSERT_TRUE(encoded.grad().defined());
  for (int c = 0; c < 9; ++c) {
    if (c < 2) continue;  // a flat target and flat start: the normal slope gradient is ~0
    EXPECT_GT(encoded.grad().select(1, c).abs().sum().item<double>(), 0.0) << "channel " << c;
  }
}

TEST(CaptureViewLoss, ScenesLookFromTheCaptureCameraWithLightsAbove) {
  auto gen = make_cpu_generator(6);
  const auto scenes = sample_capture_view_scenes(64, 3, gen, at::kFloat);
  ASSERT_EQ(scenes.size(), 3u);
  const FlashGeometry geometry;
  for (const auto& s : scenes) {
    EXPECT_EQ(s.camera.kind, Emitter::Kind::kPoint);
    EXPECT_NEAR(s.camera.where.select(1, 2).min().item<double>(), geometry.camera_distance(), 1e-5);
    EXPECT_EQ(s.light.emitter.kind, Emitter::Kind::kPoint);
    const at::Tensor d = s.light.emitter.where.norm(2, 1);
    EXPECT_GE(d.min().item<double>(), 1.0 - 1e-5);
    EXPECT_LE(d.max().item<double>(), 2.5 + 1e-5);
    // Up to grazing (zenith sin^2 <= 0.9), never below the plane.
    EXPECT_GE((s.light.emitter.where.select(1, 2) / d).min().item<double>(), std::sqrt(0.1) - 1e-4);
    // Intensity pi * d^2 keeps a white Lambertian texel under the light at ~1.
    EXPECT_TRUE(s.light.intensity.squeeze(1).allclose(d.square() * M_PI, 1e-4));
  }
}

TEST(CaptureViewLoss, NormalAndViewTermsAddToTheLossAndReachTheMaps) {
  Svbrdf target = constant_svbrdf(2, 16, 16, 0.5, 0.4, 0.04);
  Svbrdf same = constant_svbrdf(2, 16, 16, 0.5, 0.4, 0.04);
  RenderingLossOptions relit;
  relit.capture_view_configs = 3;
  relit.capture_view_weight = 1.0;
  relit.normal_weight = 1.0;
  auto gen = make_cpu_generator(7);
  EXPECT_EQ(training_loss(same, target, relit, gen).item<double>(), 0.0);
  // A tilted normal: the normal term alone adds weight * mean |delta n|.
  Svbrdf tilted = same;
  tilted.normal = at::tensor({0.6f, 0.0f, 0.8f}).view({1, 3, 1, 1}).expand({2, 3, 16, 16});
  RenderingLossOptions normal_only;
  normal_only.diffuse_configs = 1;
  normal_only.specular_configs = 0;
  normal_only.normal_weight = 1.0;
  auto g1 = make_cpu_generator(8), g2 = make_cpu_generator(8);
  RenderingLossOptions plain = normal_only;
  plain.normal_weight = 0.0;
  const double with = training_loss(tilted, target, normal_only, g1).item<double>();
  const double without = training_loss(tilted, target, plain, g2).item<double>();
  EXPECT_NEAR(with - without, (0.6 + 0.2) / 3.0, 1e-5);
  // The view term sees a brighter diffuse in linear radiance and passes a
  // gradient to it.
  Svbrdf bright = same;
  bright.diffuse = at::full({2, 3, 16, 16}, 0.7f).requires_grad_(true);
  RenderingLossOptions view_only;
  view_only.diffuse_configs = 0;
  view_only.specular_configs = 1;
  view_only.capture_view_configs = 2;
  view_only.capture_view_weight = 1.0;
  RenderingLossOptions no_view = view_only;
  no_view.capture_view_weight = 0.0;
  auto g3 = make_cpu_generator(9), g4 = make_cpu_generator(9);
  at::Tensor loss = training_loss(bright, target, view_only, g3);
  EXPECT_GT(loss.item<double>(), training_loss(bright, target, no_view, g4).item<double>());
  loss.backward();
  EXPECT_GT(bright.diffuse.grad().abs().sum().item<double>(), 0.0);
}

TEST(MapTerms, DiffuseAndSpecularWeightsAddTheirLogL1AndReachTheirMap) {
  const Svbrdf target = constant_svbrdf(2, 8, 8, 0.5, 0.4, 0.04);
  Svbrdf metal = constant_svbrdf(2, 8, 8, 0.5, 0.4, 0.04);
  metal.specular = at::full({2, 3, 8, 8}, 0.3f).requires_grad_(true);
  metal.diffuse = at::full({2, 3, 8, 8}, 0.1f).requires_grad_(true);
  const at::Tensor terms = added_terms(metal, target, [](RenderingLossOptions& o) {
    o.specular_weight = 2.0;
    o.diffuse_weight = 0.5;
  });
  const double specular_term = std::log(0.31 / 0.05), diffuse_term = std::log(0.51 / 0.11);
  EXPECT_NEAR(terms.item<double>(), 2.0 * specular_term + 0.5 * diffuse_term, 1e-4);
  terms.backward();
  EXPECT_GT(metal.specular.grad().min().item<double>(), 0.0);  // pulled down, towards 0.04
  EXPECT_LT(metal.diffuse.grad().max().item<double>(), 0.0);   // pulled up, towards 0.5
}

TEST(MapTerms, ImprintSeesAHoleUnderTheHighlightAndNotTheLevel) {
  // A textured truth (the term compares shapes, so a flat one would hide a wrong mean).
  auto gen = make_cpu_generator(8);
  Svbrdf truth = constant_svbrdf(1, 64, 64, 0.5, 0.4, 0.04);
  truth.diffuse = at::rand({1, 3, 64, 64}, gen) * 0.05 + 0.02;
  truth.roughness = at::rand({1, 1, 64, 64}, gen) * 0.2 + 0.3;
  EXPECT_NEAR(imprint_loss(truth, truth).item<double>(), 0.0, 1e-6);

  // Brighter by a constant per channel, rougher by a constant: a level error, not a shape.
  Svbrdf level = truth;
  level.diffuse = truth.diffuse * at::tensor({2.0f, 0.5f, 1.3f}).view({1, 3, 1, 1});
  level.roughness = truth.roughness + 0.1;
  EXPECT_LT(imprint_loss(level, truth).item<double>(), 0.01);

  // The network's failure: a darker disc in the diffuse and a ring in the roughness, where
  // the highlight was, dug into a prediction that is otherwise the truth.
  const at::Tensor x = at::arange(64, at::kFloat).sub(31.5).div(32.0);
  const at::Tensor r = (x.view({1, 64}).square() + x.view({64, 1}).square()).sqrt();
  const at::Tensor disc = (r < 0.25).to(at::kFloat).view({1, 1, 64, 64});
  const at::Tensor ring = ((r > 0.25) & (r < 0.4)).to(at::kFloat).view({1, 1, 64, 64});
  Svbrdf hole = truth;
  hole.diffuse = (truth.diffuse * (1.0 - 0.4 * disc)).requires_grad_(true);
  hole.roughness = (truth.roughness - 0.15 * ring).requires_grad_(true);
  const at::Tensor loss = imprint_loss(hole, truth);
  EXPECT_GT(loss.item<double>(), 0.05);
  loss.backward();
  // Filled in and smoothed out: pushed up inside the disc and the ring, down outside.
  EXPECT_LT((hole.diffuse.grad() * disc).sum().item<double>(), 0.0);
  EXPECT_GT((hole.diffuse.grad() * (1.0 - disc)).sum().item<double>(), 0.0);
  EXPECT_LT((hole.roughness.grad() * ring).sum().item<double>(), 0.0);

  // Through training_loss, with its weight.
  const at::Tensor term =
      added_terms(hole, truth, [](RenderingLossOptions& o) { o.imprint_weight = 3.0; });
  EXPECT_NEAR(term.item<double>(), 3.0 * loss.item<double>(), 1e-4);
}

TEST(MapTerms, GrainSeesASmoothedPatchAndNotTheLevel) {
  auto gen = make_cpu_generator(9);
  Svbrdf truth = constant_svbrdf(1, 64, 64, 0.5, 0.4, 0.04);
  truth.diffuse = at::rand({1, 3, 64, 64}, gen) * 0.05 + 0.02;
  EXPECT_NEAR(grain_loss(truth, truth).item<double>(), 0.0, 1e-6);

  Svbrdf level = truth;
  level.diffuse = truth.diffuse * at::tensor({2.0f, 0.5f, 1.3f}).view({1, 3, 1, 1});
  EXPECT_LT(grain_loss(level, truth).item<double>(), 0.01);
  // The imprint term is blind to what this one sees, and the other way round.
  EXPECT_LT(imprint_loss(level, truth).item<double>(), 0.01);

  // The failure left after the imprint term: the hole filled with a smooth patch, its level
  // right and its grain mostly gone. The patch covers whole cells (4 x 4 texels here), so the
  // cells outside it are untouched.
  const at::Tensor inside = at::zeros({1, 1, 64, 64});
  inside.slice(2, 16, 48).slice(3, 16, 48).fill_(1.0);
  const at::Tensor level_mean = truth.diffuse.mean({2, 3}, true);
  const at::Tensor smooth = level_mean + 0.2 * (truth.diffuse - level_mean);
  Svbrdf patch = truth;
  patch.diffuse = (truth.diffuse * (1.0 - inside) + smooth * inside).requires_grad_(true);
  const at::Tensor loss = grain_loss(patch, truth);
  EXPECT_GT(loss.item<double>(), 0.03);
  EXPECT_LT(imprint_loss(patch, truth).item<double>(), 0.5 * loss.item<double>());
  loss.backward();
  // Descent moves the patch's texels away from their mean: the grain is asked back.
  const at::Tensor away = (patch.diffuse.detach() - level_mean).sign() * inside;
  EXPECT_LT((patch.diffuse.grad() * away).sum().item<double>(), 0.0);
  EXPECT_NEAR((patch.diffuse.grad() * (1.0 - inside)).abs().sum().item<double>(), 0.0, 1e-3);

  const at::Tensor term =
      added_terms(patch, truth, [](RenderingLossOptions& o) { o.grain_weight = 2.0; });
  EXPECT_NEAR(term.item<double>(), 2.0 * loss.item<double>(), 1e-4);
}

TEST(RenderingLoss, RefusesEmptyConfigurations) {
  auto gen = make_cpu_generator(5);
  RenderingLossOptions none;
  none.diffuse_configs = 0;
  none.specular_configs = 0;
  EXPECT_THROW(sample_loss_scenes(1, none, gen, at::kFloat), Error);
  EXPECT_THROW(sample_cosine_hemisphere(-1, gen), Error);
}

}  // namespace
}  // namespace flashmat
