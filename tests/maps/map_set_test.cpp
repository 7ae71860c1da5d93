// Exported map sets: round trips, the on-disk conventions, and error paths.
#include <gtest/gtest.h>

#include <fstream>

#include "flashmat/maps/map_io.h"
#include "maps_test_util.h"

namespace flashmat {
namespace {

using test::error_code_of;
using test::max_abs_diff;

// atan2(|a x b|, a.b) in double: acos of a float dot product cannot resolve 0.01 degrees.
double max_angle_degrees(const at::Tensor& a, const at::Tensor& b) {
  const at::Tensor x = a.to(at::kDouble), y = b.to(at::kDouble);
  const at::Tensor sine = at::cross(x, y, 1).norm(2, 1), cosine = (x * y).sum(1);
  return at::atan2(sine, cosine).max().item<double>() * 180.0 / M_PI;
}

TEST(MapSet, RoundTripErrorBounds) {
  at::set_num_threads(2);
  const Svbrdf maps = test::random_maps(24, 20, 3);
  test::ScratchDir dir;
  write_maps(dir.path() / "eight", maps);
  const Svbrdf eight = read_maps(dir.path() / "eight");
  eight.check();
  EXPECT_EQ(eight.height(), 24);
  EXPECT_EQ(eight.width(), 20);
  // Unit normals come back unit length; 1/255 per component is at most about half a degree here.
  EXPECT_LE(max_abs_diff(eight.normal.norm(2, 1), at::ones({1, 24, 20})), 1e-5);
  EXPECT_LT(max_angle_degrees(eight.normal, maps.normal), 1.0);
  EXPECT_LE(max_abs_diff(eight.roughness, maps.roughness), 0.5 / 255 + 1e-6);
  // Albedos pass through the sRGB curve, whose slope is at most 2.4 in linear terms.
  EXPECT_LE(max_abs_diff(eight.diffuse, maps.diffuse), 2.4 * 0.5 / 255);
  EXPECT_LE(max_abs_diff(eight.specular, maps.specular), 2.4 * 0.5 / 255);

  MapIoOptions sixteen;
  sixteen.bit_depth = 16;
  write_maps(dir.path() / "sixteen", maps, sixteen);
  const Svbrdf fine = read_maps(dir.path() / "sixteen", sixteen);
  EXPECT_LT(max_angle_degrees(fine.normal, maps.normal), 0.01);
  EXPECT_LE(max_abs_diff(fine.roughness, maps.roughness), 0.5 / 65535 + 1e-7);
  EXPECT_LE(max_abs_diff(fine.diffuse, maps.diffuse), 2.4 * 0.5 / 65535 + 1e-6);
}

TEST(MapSet, ColourMapsAreSrgbOnDiskAndTheRestLinear) {
  const Svbrdf maps = test::random_maps(8, 8, 5);
  const at::Tensor raw_diffuse = decode_png(encode_map_png(maps, MapKind::kDiffuse));
  EXPECT_LE(max_abs_diff(raw_diffuse, linear_to_srgb(maps.diffuse[0])), 0.5 / 255 + 1e-6);
  const at::Tensor raw_specular = decode_png(encode_map_png(maps, MapKind::kSpecular));
  EXPECT_LE(max_abs_diff(raw_specular, linear_to_srgb(maps.specular[0])), 0.5 / 255 + 1e-6);
  const at::Tensor raw_roughness = decode_png(encode_map_png(maps, MapKind::kRoughness));
  EXPECT_EQ(raw_roughness.size(0), 1);  // a grey PNG
  EXPECT_LE(max_abs_diff(raw_roughness, maps.roughness[0]), 0.5 / 255 + 1e-6);
  const at::Tensor raw_normal = decode_png(encode_map_png(maps, MapKind::kNormal));
  EXPECT_LE(max_abs_diff(raw_normal, (maps.normal[0] + 1) / 2), 0.5 / 255 + 1e-6);

  MapIoOptions linear;
  linear.srgb_albedo = false;
  const at::Tensor raw_linear = decode_png(encode_map_png(maps, MapKind::kDiffuse, linear));
  EXPECT_LE(max_abs_diff(raw_linear, maps.diffuse[0]), 0.5 / 255 + 1e-6);
}

TEST(MapSet, DirectXFlipsTheGreenChannel) {
  Svbrdf maps = constant_svbrdf(1, 4, 4, 0.5, 0.5, 0.04);
  maps.normal.select(1, 0).fill_(0.0);
  maps.normal.select(1, 1).fill_(0.6);  // tilted towards +y (up the image)
  maps.normal.select(1, 2).fill_(0.8);
  MapIoOptions directx;
  directx.normal_convention = NormalConvention::kDirectX;
  const std::vector<uint8_t> gl_bytes = encode_map_png(maps, MapKind::kNormal);
  const std::vector<uint8_t> dx_bytes = encode_map_png(maps, MapKind::kNormal, directx);
  EXPECT_NEAR(decode_png(gl_bytes)[1][0][0].item<float>(), 0.8, 0.5 / 255 + 1e-6);
  EXPECT_NEAR(decode_png(dx_bytes)[1][0][0].item<float>(), 0.2, 0.5 / 255 + 1e-6);
  EXPECT_NEAR(decode_png(dx_bytes)[0][0][0].item<float>(), 0.5, 0.5 / 255 + 1e-6);  // red kept
  // Read with the convention it was written in, the normal comes back; with the other, y flips.
  EXPECT_NEAR(decode_map_png(dx_bytes, MapKind::kNormal, directx)[0][1][2][2].item<float>(), 0.6,
              0.01);
  EXPECT_NEAR(decode_map_png(dx_bytes, MapKind::kNormal)[0][1][2][2].item<float>(), -0.6, 0.01);
}

TEST(MapSet, DegenerateStoredNormalsBecomeUp) {
  // A mid-grey "normal map" decodes to an almost zero vector: renormalising it must not blow up.
  for (int bits : {8, 16}) {
    PngOptions png;
    png.bit_depth = bits;
    const std::vector<uint8_t> grey = encode_png(at::full({3, 2, 2}, 0.5), png);
    const at::Tensor n = decode_map_png(grey, MapKind::kNormal);
    EXPECT_TRUE(at::isfinite(n).all().item<bool>());
    EXPECT_LE(max_abs_diff(n.select(1, 2), at::ones({1, 2, 2})), 1e-6) << bits;
  }
}

TEST(MapSet, ErrorPaths) {
  test::ScratchDir dir;
  EXPECT_EQ(error_code_of([&] { read_maps(dir.path() / "nothing_here"); }), ErrorCode::kIoError);
  const Svbrdf two = constant_svbrdf(2, 4, 4, 0.5, 0.5, 0.04);
  EXPECT_EQ(error_code_of([&] { write_maps(dir.path() / "two", two); }),
            ErrorCode::kInvalidArgument);
  Svbrdf broken = constant_svbrdf(1, 4, 4, 0.5, 0.5, 0.04);
  broken.roughness = at::zeros({1, 3, 4, 4});
  EXPECT_EQ(error_code_of([&] { encode_map_png(broken, MapKind::kRoughness); }),
            ErrorCode::kInvalidArgument);
  MapIoOptions bad_depth;
  bad_depth.bit_depth = 4;
  EXPECT_EQ(error_code_of([&] {
              encode_map_png(constant_svbrdf(1, 4, 4, 0.5, 0.5, 0.04), MapKind::kDiffuse,
                             bad_depth);
            }),
            ErrorCode::kInvalidArgument);

  // One map of a different size.
  write_maps(dir.path() / "mixed", constant_svbrdf(1, 8, 8, 0.5, 0.5, 0.04));
  write_png(dir.path() / "mixed" / "specular.png", at::zeros({3, 4, 4}));
  EXPECT_EQ(error_code_of([&] { read_maps(dir.path() / "mixed"); }), ErrorCode::kCorruptImage);
  // One map replaced by garbage.
  write_maps(dir.path() / "garbage", constant_svbrdf(1, 8, 8, 0.5, 0.5, 0.04));
  {
    std::ofstream out(dir.path() / "garbage" / "normal.png", std::ios::binary);
    out << "this is not a png";
  }
  EXPECT_EQ(error_code_of([&] { read_maps(dir.path() / "garbage"); }), ErrorCode::kNotAnImage);
}

}  // namespace
}  // namespace flashmat
