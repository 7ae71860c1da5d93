// Noise and pattern primitives: statistics, determinism, geometry of the patterns.
#include "flashmat/synth/noise.h"

#include <gtest/gtest.h>

#include "flashmat/base/error.h"
#include "flashmat/synth/synth.h"

namespace flashmat::noise {
namespace {

class NoiseTest : public ::testing::Test {
 protected:
  void SetUp() override { at::set_num_threads(2); }
};

at::Tensor seeds_of(std::vector<int> v) { return at::tensor(v, at::kInt); }

TEST_F(NoiseTest, FbmIsStandardisedPerSampleAndChannel) {
  at::Generator gen = make_cpu_generator(1);
  at::Tensor f = fbm({3, 2, 64, 96}, {4, 5, 0.5}, gen);
  ASSERT_EQ(f.sizes(), at::IntArrayRef({3, 2, 64, 96}));
  // Standardised before the last (bilinear) upsampling step, which smooths a little.
  at::Tensor mean = f.mean({2, 3}), stddev = f.std({2, 3}, false);
  EXPECT_LT(mean.abs().max().item<double>(), 0.02);
  EXPECT_GT(stddev.min().item<double>(), 0.9);
  EXPECT_LT(stddev.max().item<double>(), 1.01);
}

TEST_F(NoiseTest, FbmIsReproducibleForASeed) {
  at::Generator a = make_cpu_generator(7), b = make_cpu_generator(7), c = make_cpu_generator(8);
  at::Tensor fa = fbm({2, 1, 32, 32}, {3, 4, 0.6}, a);
  at::Tensor fb = fbm({2, 1, 32, 32}, {3, 4, 0.6}, b);
  at::Tensor fc = fbm({2, 1, 32, 32}, {3, 4, 0.6}, c);
  EXPECT_TRUE(at::equal(fa, fb));
  EXPECT_GT((fa - fc).abs().mean().item<double>(), 0.1);
}

TEST_F(NoiseTest, FbmGainShiftsEnergyToFineOctaves) {
  // Mean absolute neighbour difference grows with the share of fine octaves.
  auto roughness_of = [](double gain) {
    at::Generator gen = make_cpu_generator(3);
    at::Tensor f = fbm({4, 1, 128, 128}, {4, 6, gain}, gen);
    return (f.narrow(3, 1, 127) - f.narrow(3, 0, 127)).abs().mean().item<double>();
  };
  EXPECT_GT(roughness_of(0.9), 1.5 * roughness_of(0.3));
}

TEST_F(NoiseTest, StretchedFbmVariesFasterAcrossThanAlong) {
  at::Generator gen = make_cpu_generator(2);
  at::Tensor f = fbm({2, 1, 128, 128}, {2, 5, 0.6, 8.0}, gen);
  const double along_x = (f.narrow(3, 1, 127) - f.narrow(3, 0, 127)).abs().mean().item<double>();
  const double along_y = (f.narrow(2, 1, 127) - f.narrow(2, 0, 127)).abs().mean().item<double>();
  EXPECT_LT(along_x * 3, along_y);
}

TEST_F(NoiseTest, TileableFbmWrapsAround) {
  at::Generator gen = make_cpu_generator(4);
  at::Tensor f = fbm({2, 1, 64, 64}, {4, 4, 0.5, 1.0, true}, gen);
  const double inner = (f.narrow(3, 1, 63) - f.narrow(3, 0, 63)).abs().mean().item<double>();
  const double seam_x = (f.narrow(3, 0, 1) - f.narrow(3, 63, 1)).abs().mean().item<double>();
  const double seam_y = (f.narrow(2, 0, 1) - f.narrow(2, 63, 1)).abs().mean().item<double>();
  EXPECT_LT(seam_x, 2.0 * inner);
  EXPECT_LT(seam_y, 2.0 * inner);
}

TEST_F(NoiseTest, FbmRejectsBadOptions) {
  at::Generator gen = make_cpu_generator(0);
  EXPECT_THROW(fbm({1, 1, 32, 32}, {0.5, 4, 0.5}, gen), Error);
  EXPECT_THROW(fbm({1, 1, 32, 32}, {4, 0, 0.5}, gen), Error);
  EXPECT_THROW(fbm({1, 1, 32, 32}, {4, 4, 1.5}, gen), Error);
  EXPECT_THROW(fbm({0, 1, 32, 32}, {4, 4, 0.5}, gen), Error);
}

TEST_F(NoiseTest, CellRandomIsUniformAndDeterministic) {
  at::Tensor ix = at::arange(-200, 200, at::kInt).view({1, 1, 1, -1}).expand({1, 1, 100, 400});
  at::Tensor iy = at::arange(0, 100, at::kInt).view({1, 1, -1, 1}).expand({1, 1, 100, 400});
  at::Tensor r = cell_random(ix, iy, seeds_of({5}).view({1, 1, 1, 1}));
  EXPECT_GE(r.min().item<double>(), 0.0);
  EXPECT_LT(r.max().item<double>(), 1.0);
  EXPECT_NEAR(r.mean().item<double>(), 0.5, 0.01);
  EXPECT_NEAR(r.var().item<double>(), 1.0 / 12.0, 0.005);
  EXPECT_TRUE(at::equal(r, cell_random(ix, iy, seeds_of({5}).view({1, 1, 1, 1}))));
  at::Tensor other = cell_random(ix, iy, seeds_of({6}).view({1, 1, 1, 1}));
  EXPECT_LT((r == other).to(at::kFloat).mean().item<double>(), 0.01);
}

TEST_F(NoiseTest, CellularDistancesAreOrderedAndExactWithoutJitter) {
  at::Tensor coords = plane_coords(64, 64, at::kFloat) * 3.0;
  Cellular c = cellular(coords, seeds_of({1}), 0.0);
  EXPECT_TRUE((c.f1 <= c.f2 + 1e-6).all().item<bool>());
  // Without jitter the nearest point is the centre of the pixel's own cell.
  at::Tensor local = coords - at::floor(coords) - 0.5;
  at::Tensor expected = local.square().sum(1, true).sqrt();
  EXPECT_LT((c.f1 - expected).abs().max().item<double>(), 1e-4);  // ids ride in low bits

  Cellular j = cellular(coords, seeds_of({1}), 1.0);
  EXPECT_TRUE((j.f1 <= j.f2 + 1e-6).all().item<bool>());
  EXPECT_LT(j.f1.max().item<double>(), 1.5);
  EXPECT_GE(j.id.min().item<double>(), 0.0);
  EXPECT_LT(j.id.max().item<double>(), 1.0);
  at::Tensor b = bumps(j, 0.5);
  EXPECT_GE(b.min().item<double>(), 0.0);
  EXPECT_LE(b.max().item<double>(), 1.0);
}

TEST_F(NoiseTest, TileGridMeasuresDistanceToTheBorder) {
  at::Tensor coords = plane_coords(64, 64, at::kFloat) * 2.0;
  at::Tensor one = at::ones({1}), zero = at::zeros({1});
  TileGrid g = tile_grid(coords, one, zero, seeds_of({3}));
  at::Tensor f = coords - at::floor(coords);
  at::Tensor expected = at::minimum(f, 1.0 - f).amin(1, true);
  EXPECT_LT((g.edge_distance - expected).abs().max().item<double>(), 1e-5);
  EXPECT_LE(g.edge_distance.max().item<double>(), 0.5);
  // A running bond shifts every other row by half a tile: ids differ between the two layouts.
  TileGrid bond = tile_grid(coords, one, at::full({1}, 0.5), seeds_of({3}));
  EXPECT_FALSE(at::equal(bond.id, g.id));
  EXPECT_GE(bond.local.min().item<double>(), 0.0);
  EXPECT_LT(bond.local.max().item<double>(), 1.0);
}

TEST_F(NoiseTest, PlainWeaveAlternatesWarpAndWeft) {
  at::Tensor coords = plane_coords(128, 128, at::kFloat) * 8.0;
  Weave w = weave(coords, WeavePattern::kPlain, 0.2, seeds_of({2}));
  EXPECT_GE(w.height.min().item<double>(), 0.0);
  EXPECT_LE(w.height.max().item<double>(), 1.0 + 1e-6);
  EXPECT_NEAR(w.warp.mean().item<double>(), 0.5, 0.08);
  // Gaps: some pixels lie between threads, well below the thread tops.
  EXPECT_LT(w.height.min().item<double>(), 0.5);
  EXPECT_THROW(weave(coords, WeavePattern::kTwill, 0.95, seeds_of({2})), Error);
}

TEST_F(NoiseTest, RingDistanceIsTheDistanceToTheTrunkAxis) {
  at::Tensor coords = plane_coords(16, 16, at::kFloat);
  at::Tensor r = ring_distance(coords, at::full({1}, 0.2), at::full({1}, 0.5), at::zeros({1}));
  at::Tensor y = coords.narrow(1, 1, 1) - 0.2;
  EXPECT_TRUE(at::allclose(r, (y * y + 0.25).sqrt()));
}

TEST_F(NoiseTest, ScratchesAreThinLinesOfPartialCoverage) {
  at::Generator gen = make_cpu_generator(5);
  at::Tensor s = scratches({2, 1, 128, 128}, {30, 0.05, 0.3, 0.0, 3.14, 1.0}, gen);
  EXPECT_GE(s.min().item<double>(), 0.0);
  EXPECT_LE(s.max().item<double>(), 1.0);
  const double covered = (s > 0).to(at::kFloat).mean().item<double>();
  EXPECT_GT(covered, 0.005);
  EXPECT_LT(covered, 0.3);
}

TEST_F(NoiseTest, HeightToNormalFollowsTheSlope) {
  at::Tensor flat = at::zeros({1, 1, 16, 16});
  at::Tensor n = height_to_normal(flat, 1.0);
  EXPECT_TRUE(at::allclose(n.narrow(1, 2, 1), at::ones({1, 1, 16, 16})));
  // h = 0.5 x (x to the right, plane units): normal ~ (-0.5, 0, 1) normalised.
  at::Tensor ramp = plane_coords(16, 16, at::kFloat).narrow(1, 0, 1) * 0.5;
  at::Tensor r = height_to_normal(ramp, 1.0);
  const double inv = 1.0 / std::sqrt(1.25);
  EXPECT_NEAR(r[0][0][8][8].item<double>(), -0.5 * inv, 1e-5);
  EXPECT_NEAR(r[0][1][8][8].item<double>(), 0.0, 1e-6);
  EXPECT_NEAR(r[0][2][8][8].item<double>(), inv, 1e-5);
  // h rising upwards (+y) tilts the normal towards -y; strength scales the slope.
  at::Tensor up = plane_coords(16, 16, at::kFloat).narrow(1, 1, 1) * 0.5;
  at::Tensor u2 = height_to_normal(up, 2.0);
  EXPECT_NEAR(u2[0][1][8][8].item<double>(), -1.0 / std::sqrt(2.0), 1e-5);
  at::Tensor len = u2.square().sum(1).sqrt();
  EXPECT_LT((len - 1).abs().max().item<double>(), 1e-5);
}

}  // namespace
}  // namespace flashmat::noise
