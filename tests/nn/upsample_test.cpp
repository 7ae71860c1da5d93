// Photo-guided upsampling (upsample.h): sizes, the photo's detail in the diffuse, and what
// must stay out of it.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "flashmat/base/error.h"
#include "flashmat/refine/upsample.h"
#include "flashmat/render/render.h"

namespace flashmat {
namespace {

// A matte material with fine albedo texture (a checker of 2-pixel squares at `side`).
Svbrdf fine_material(int64_t side) {
  Svbrdf m = constant_svbrdf(1, side, side, 0.4, 0.8, 0.04);
  at::Tensor i = at::arange(side).div(2, "floor");
  at::Tensor checker = ((i.view({side, 1}) + i.view({1, side})) % 2).to(at::kFloat);
  m.diffuse = m.diffuse * (0.7 + 0.6 * checker).view({1, 1, side, side});
  return m;
}

double correlation(const at::Tensor& a, const at::Tensor& b) {
  at::Tensor x = a.flatten() - a.mean(), y = b.flatten() - b.mean();
  return ((x * y).sum() / (x.norm() * y.norm()).clamp_min(1e-12)).item<double>();
}

TEST(Upsample, BringsThePhotosFineAlbedoDetailIntoTheDiffuse) {
  const int64_t side = 256;
  const Svbrdf truth = fine_material(side);
  const at::Tensor photo = render_flash(truth).clamp(0, 1);
  // What a network at 64 px could know: the truth averaged down.
  const Svbrdf coarse{at::avg_pool2d(truth.normal, 4, 4), at::avg_pool2d(truth.diffuse, 4, 4),
                      at::avg_pool2d(truth.roughness, 4, 4), at::avg_pool2d(truth.specular, 4, 4)};
  const Svbrdf bicubic = upsample_bicubic(coarse, side, side);
  const Svbrdf guided = upsample_maps(coarse, photo);
  ASSERT_EQ(guided.height(), side);
  ASSERT_EQ(guided.width(), side);
  const at::Tensor texture = truth.diffuse.mean(1);
  EXPECT_LT(correlation(bicubic.diffuse.mean(1), texture), 0.2);
  EXPECT_GT(correlation(guided.diffuse.mean(1), texture), 0.6);
  // The level stays the network's: only detail comes from the photo.
  EXPECT_NEAR(guided.diffuse.mean().item<double>(), bicubic.diffuse.mean().item<double>(), 0.02);
  EXPECT_TRUE(at::allclose(guided.roughness, bicubic.roughness));
  EXPECT_TRUE(at::allclose(guided.normal, bicubic.normal));
}

TEST(Upsample, ClippedPixelsBringNoDetail) {
  const int64_t side = 128;
  const Svbrdf truth = fine_material(side);
  const at::Tensor photo = at::ones({1, 3, side, side});  // all clipped
  const Svbrdf coarse = upsample_bicubic(truth, 32, 32);
  const Svbrdf guided = upsample_maps(coarse, photo);
  EXPECT_TRUE(at::allclose(guided.diffuse, upsample_bicubic(coarse, side, side).diffuse, 1e-4, 1e-4));
}

TEST(Upsample, SameSizeIsUnchangedAndOddFactorsAreRefused) {
  const Svbrdf maps = constant_svbrdf(1, 64, 64, 0.5, 0.5, 0.04);
  EXPECT_TRUE(at::equal(upsample_maps(maps, at::full({1, 3, 64, 64}, 0.3)).diffuse, maps.diffuse));
  EXPECT_THROW(upsample_maps(maps, at::zeros({1, 3, 100, 100})), Error);
  EXPECT_THROW(upsample_maps(maps, at::zeros({1, 3, 128, 192})), Error);
  EXPECT_THROW(upsample_maps(maps, at::zeros({2, 3, 128, 128})), Error);
}

}  // namespace
}  // namespace flashmat
