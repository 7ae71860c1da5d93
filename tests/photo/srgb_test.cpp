#include <gtest/gtest.h>

#include <cmath>

#include "flashmat/base/error.h"
#include "flashmat/photo/photo.h"

namespace flashmat {
namespace {

TEST(Srgb, KnownValues) {
  EXPECT_FLOAT_EQ(srgb_to_linear(0.0f), 0.0f);
  EXPECT_FLOAT_EQ(srgb_to_linear(1.0f), 1.0f);
  EXPECT_NEAR(srgb_to_linear(0.5f), 0.214041f, 1e-5);
  EXPECT_NEAR(srgb_to_linear(0.04f), 0.04f / 12.92f, 1e-7);  // linear segment
  EXPECT_NEAR(linear_to_srgb(0.214041f), 0.5f, 1e-5);
  EXPECT_NEAR(linear_to_srgb(0.002f), 0.002f * 12.92f, 1e-7);
}

TEST(Srgb, RoundTripAndMonotonic) {
  float previous = -1.0f;
  for (int i = 0; i <= 1000; ++i) {
    const float v = i / 1000.0f;
    const float linear = srgb_to_linear(v);
    EXPECT_GT(linear, previous);
    previous = linear;
    EXPECT_NEAR(linear_to_srgb(linear), v, 2e-6) << v;
    EXPECT_NEAR(srgb_to_linear(linear_to_srgb(v)), v, 2e-6) << v;
  }
}

TEST(Srgb, ContinuousAtTheSegmentJoin) {
  EXPECT_NEAR(srgb_to_linear(0.04045f - 1e-6f), srgb_to_linear(0.04045f + 1e-6f), 1e-6);
  EXPECT_NEAR(linear_to_srgb(0.0031308f - 1e-7f), linear_to_srgb(0.0031308f + 1e-7f), 1e-5);
}

TEST(Srgb, ClampsOutOfRangeAndNan) {
  EXPECT_EQ(srgb_to_linear(-0.5f), 0.0f);
  EXPECT_EQ(srgb_to_linear(2.0f), 1.0f);
  EXPECT_EQ(linear_to_srgb(std::nanf("")), 0.0f);
}

TEST(FocalLength, FieldOfViewAcrossTheLongerSide) {
  EXPECT_NEAR(fov_from_focal_length_35mm(18.0), 90.0, 1e-9);
  EXPECT_NEAR(fov_from_focal_length_35mm(26.0), 2 * std::atan(18.0 / 26.0) * 180 / M_PI, 1e-9);
  EXPECT_NEAR(fov_from_focal_length_35mm(26.0), kDefaultPhoneFovDegrees, 0.1);
  EXPECT_THROW(fov_from_focal_length_35mm(0.0), Error);
  EXPECT_THROW(fov_from_focal_length_35mm(-5.0), Error);
}

}  // namespace
}  // namespace flashmat
