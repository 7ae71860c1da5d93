// The normal oracle: what one flash photo shows of the relief, every other map known.
#include "flashmat/train/normal_oracle.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "flashmat/base/error.h"
#include "flashmat/synth/noise.h"
#include "flashmat/synth/synth.h"

namespace flashmat {
namespace {

class NormalOracleTest : public ::testing::Test {
 protected:
  void SetUp() override { at::set_num_threads(2); }
};

// One matte material whose relief is `height` [1,1,S,S] (plane units).
EvalSet relief_set(const at::Tensor& height) {
  const int64_t S = height.size(2);
  EvalSet set;
  set.maps = constant_svbrdf(1, S, S, 0.4, 0.6, 0.04);
  set.maps.normal = noise::height_to_normal(height);
  set.photos = at::zeros({1, 3, S, S});
  set.source = "test";
  return set;
}

double normal_rmse(const Svbrdf& a, const Svbrdf& b) {
  return ((a.normal - b.normal) * 0.5).square().mean().sqrt().item<double>();
}

TEST_F(NormalOracleTest, ReliefShowsWhereTheFlashIsObliqueAndHardlyUnderIt) {
  // A texel's shading changes to first order only with its tilt towards the flash's foot
  // point, in proportion to the sine of the angle the flash makes with the vertical there: on
  // an annulus away from the centre (r 0.5 to 0.9) rings are recovered; the same rings in the
  // middle of the frame (r < 0.3), where the flash is within 8 degrees of the vertical,
  // hardly change the photo and are recovered far less.
  const int64_t S = 96;
  at::Tensor xy = noise::plane_coords(S, S, at::kFloat);
  at::Tensor x = xy.narrow(1, 0, 1), y = xy.narrow(1, 1, 1);
  at::Tensor r = (x * x + y * y).sqrt();
  auto rings = [&](double from, double to) {
    return 0.005 * at::sin(2 * M_PI * (r - from) / ((to - from) / 4)) *
           ((r > from) & (r < to)).to(at::kFloat);
  };
  NormalOracleOptions o;
  o.steps = 200;
  auto ratio = [&](const at::Tensor& h) {
    const EvalSet set = relief_set(h);
    Svbrdf flat = set.maps;
    flat.normal = at::zeros_like(flat.normal);
    flat.normal.narrow(1, 2, 1).fill_(1.0);
    return normal_rmse(normal_oracle_maps(set, o), set.maps) / normal_rmse(flat, set.maps);
  };
  const double oblique = ratio(rings(0.5, 0.9)), overhead = ratio(rings(0.0, 0.3));
  EXPECT_LT(oblique, 0.5);
  EXPECT_GT(overhead, oblique + 0.3);
}

TEST_F(NormalOracleTest, OnProceduralReliefTheFlashPhotoIsExplainedLongBeforeTheNormals) {
  // Version 6: the data the oracle's bound was measured on (models/README.md session 21).
  SynthConfig config = SynthConfig::for_version(6);
  config.size = 128;
  config.classes = {"tiles", "leather", "stone", "wood"};
  const EvalSet set = procedural_eval_set(config, 8, 99);
  NormalOracleOptions o;
  o.steps = 150;
  o.second_light = std::array<double, 3>{1.2, 0.6, 1.6};
  const NamedMetrics rows = normal_observability(set, o).rows;
  ASSERT_EQ(rows.size(), 3u);
  const EvalMetrics &flat = rows[0].second, &one = rows[1].second, &two = rows[2].second;
  auto flash_view = [](const EvalMetrics& m) {
    const double n = double(kEvaluationLights.size());
    return m.rendering * n - m.relit * (n - 1);
  };
  EXPECT_EQ(flat.diffuse, 0.0);  // every map but the normal is the truth
  // The photo explained several times better than by a flat normal, the relief far less.
  EXPECT_LT(flash_view(one), 0.25 * flash_view(flat));
  EXPECT_GT(one.normal, 0.55 * flat.normal);
  // A second light shows it.
  EXPECT_LT(two.normal, 0.5 * flat.normal);
  EXPECT_LT(two.normal, 0.6 * one.normal);
}

TEST_F(NormalOracleTest, SetsWithoutMapsAndBadOptionsAreInvalidArguments) {
  auto invalid = [](auto f) {
    try {
      f();
    } catch (const Error& e) {
      return e.code() == ErrorCode::kInvalidArgument;
    }
    return false;
  };
  EvalSet photos_only;
  photos_only.photos = at::zeros({1, 3, 16, 16});
  EXPECT_TRUE(invalid([&] { normal_oracle_maps(photos_only); }));
  const EvalSet set = relief_set(at::zeros({1, 1, 16, 16}));
  NormalOracleOptions none;
  none.steps = 0;
  EXPECT_TRUE(invalid([&] { normal_oracle_maps(set, none); }));
  NormalOracleOptions below;
  below.second_light = std::array<double, 3>{1, 0, -1};
  EXPECT_TRUE(invalid([&] { normal_oracle_maps(set, below); }));
}

}  // namespace
}  // namespace flashmat
