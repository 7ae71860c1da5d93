// Capture-time refinement (refine.h) on photos rendered from known maps: the cases the
// hypotheses are there for, and the ones where the network's maps must be kept.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "flashmat/base/error.h"
#include "flashmat/refine/refine.h"
#include "flashmat/render/render.h"

namespace flashmat {
namespace {

constexpr int64_t kSide = 128;

// A textured, flat material with a uniform finish.
Svbrdf material(double diffuse, double roughness, double specular, uint64_t seed) {
  at::manual_seed(int64_t(seed));
  Svbrdf m = constant_svbrdf(1, kSide, kSide, diffuse, roughness, specular);
  at::Tensor texture = at::avg_pool2d(at::rand({1, 1, kSide, kSide}), 5, 1, 2) * 0.6 + 0.7;
  m.diffuse = (m.diffuse * texture).clamp(0, 1);
  return m;
}

// What an exposed, clipped linear photo of the maps looks like.
at::Tensor photo_of(const Svbrdf& m, double exposure) {
  return (render_flash(m) * exposure).clamp(0, 1);
}

// Diffuse luminance in the central disk over the ring around it (1: no hole).
double centre_over_ring(const at::Tensor& diffuse) {
  at::Tensor xs = (at::arange(kSide, at::kFloat) * 2 + 1) / double(kSide) - 1;
  at::Tensor r = (xs.view({1, kSide}).square() + xs.view({kSide, 1}).square()).sqrt();
  at::Tensor l = diffuse.mean(1)[0];
  const double centre = l.index({r < 0.3}).mean().item<double>();
  const double ring = l.index({(r >= 0.5) & (r < 0.8)}).mean().item<double>();
  return centre / ring;
}

TEST(Refine, KeepsMapsThatAlreadyExplainThePhoto) {
  for (const auto& [diffuse, roughness, specular] :
       std::vector<std::array<double, 3>>{{0.5, 0.7, 0.04}, {0.03, 0.3, 0.04}, {0.01, 0.3, 0.8}}) {
    SCOPED_TRACE(testing::Message() << diffuse << " " << roughness << " " << specular);
    const Svbrdf truth = material(diffuse, roughness, specular, 1);
    std::vector<RefineReport> reports;
    const Svbrdf out = refine_maps(truth, photo_of(truth, 0.8), {}, &reports);
    ASSERT_EQ(reports.size(), 1u);
    EXPECT_FALSE(reports[0].dielectric);
    EXPECT_TRUE(at::allclose(out.diffuse, truth.diffuse));
    EXPECT_TRUE(at::allclose(out.specular, truth.specular));
    EXPECT_NEAR(reports[0].exposure[1], 0.8, 0.02);
  }
}

TEST(Refine, ADarkGlossyDielectricReadAsMetalWithAHoleIsExplainedAsADielectric) {
  const Svbrdf truth = material(0.03, 0.3, 0.04, 2);
  const at::Tensor photo = photo_of(truth, 1.0);
  // The network's failure on such photos: a dark hole in the diffuse under a bright, beige,
  // rough specular.
  Svbrdf wrong = truth;
  at::Tensor xs = (at::arange(kSide, at::kFloat) * 2 + 1) / double(kSide) - 1;
  at::Tensor r2 = (xs.view({1, kSide}).square() + xs.view({kSide, 1}).square()).view({1, 1, kSide, kSide});
  wrong.diffuse = truth.diffuse * (1 - 0.9 * (-r2 / 0.1).exp());
  wrong.specular = at::tensor({0.35f, 0.3f, 0.22f}).view({1, 3, 1, 1}).expand({1, 3, kSide, kSide}).contiguous();
  wrong.roughness = at::full_like(truth.roughness, 0.6);
  ASSERT_LT(centre_over_ring(wrong.diffuse), 0.5);

  std::vector<RefineReport> reports;
  const Svbrdf out = refine_maps(wrong, photo, {}, &reports);
  EXPECT_TRUE(reports[0].dielectric);
  EXPECT_NEAR(out.specular.mean().item<double>(), 0.04, 1e-6);
  EXPECT_NEAR(out.roughness.mean().item<double>(), 0.3, 0.08);
  EXPECT_NEAR(centre_over_ring(out.diffuse), centre_over_ring(truth.diffuse), 0.15);
  EXPECT_LT(reports[0].photo_error_after, reports[0].photo_error_before);
  EXPECT_EQ(reports[0].renders, 28);  // the default options' budget

  // A smaller budget renders no more than it allows and still finds the finish, coarser.
  for (int budget : {3, 10, 21}) {
    SCOPED_TRACE(budget);
    std::vector<RefineReport> small;
    const Svbrdf coarse = refine_maps(wrong, photo, refine_options_for_renders(budget), &small);
    EXPECT_LE(small[0].renders, budget);
    EXPECT_GE(small[0].renders, budget - 1);  // golden-section steps come in pairs
    if (budget >= 10) EXPECT_TRUE(small[0].dielectric);
    if (small[0].dielectric) EXPECT_NEAR(coarse.specular.mean().item<double>(), 0.04, 1e-6);
  }
}

TEST(Refine, AMetalWithADarkCentreIsQuestionedAndKeptWithBothScores) {
  // A real metal read right, whose diffuse happens to be darker in the middle: it looks like
  // the network's failure, so a dielectric is tried, and it explains the photo worse.
  Svbrdf metal = material(0.02, 0.3, 0.8, 3);
  at::Tensor xs = (at::arange(kSide, at::kFloat) * 2 + 1) / double(kSide) - 1;
  at::Tensor r2 = (xs.view({1, kSide}).square() + xs.view({kSide, 1}).square())
                      .view({1, 1, kSide, kSide});
  metal.diffuse = metal.diffuse * (1 - 0.9 * (-r2 / 0.1).exp());
  std::vector<RefineReport> reports;
  const Svbrdf out = refine_maps(metal, photo_of(metal, 1.0), {}, &reports);
  EXPECT_GT(reports[0].renders, 0);
  EXPECT_FALSE(reports[0].dielectric);
  EXPECT_TRUE(at::allclose(out.specular, metal.specular));
  // What was tried is reported whether or not it was kept.
  EXPECT_GT(reports[0].finish_roughness, 0.0);
  EXPECT_GT(reports[0].dielectric_score, reports[0].network_score);
}

TEST(Refine, BudgetsMapToTheSearch) {
  EXPECT_THROW(refine_options_for_renders(2), Error);
  EXPECT_THROW(refine_options_for_renders(0), Error);
  EXPECT_THROW(refine_options_for_renders(65), Error);  // the API's range, base refine_budget.h
  const RefineOptions three = refine_options_for_renders(3);
  EXPECT_EQ(three.roughness_candidates, 3);
  EXPECT_EQ(three.roughness_search_steps, 0);
  const RefineOptions full = refine_options_for_renders(28);
  EXPECT_EQ(full.roughness_candidates, RefineOptions{}.roughness_candidates);
  EXPECT_EQ(full.roughness_search_steps, RefineOptions{}.roughness_search_steps);
  EXPECT_EQ(refine_options_for_renders(64).roughness_search_steps, 24);
}

TEST(Refine, MapsNotQuestionedRenderNothing) {
  const Svbrdf truth = material(0.5, 0.7, 0.04, 3);
  std::vector<RefineReport> reports;
  refine_maps(truth, photo_of(truth, 1.0), refine_options_for_renders(64), &reports);
  EXPECT_EQ(reports[0].renders, 0);
  EXPECT_FALSE(reports[0].dielectric);
  EXPECT_DOUBLE_EQ(reports[0].photo_error_after, reports[0].photo_error_before);
}

TEST(Refine, RefusesPhotosThatDoNotMatchTheMaps) {
  const Svbrdf maps = constant_svbrdf(1, 32, 32, 0.5, 0.5, 0.04);
  EXPECT_THROW(refine_maps(maps, at::zeros({1, 3, 16, 16})), Error);
  EXPECT_THROW(refine_maps(maps, at::zeros({2, 3, 32, 32})), Error);
}

}  // namespace
}  // namespace flashmat
