// glb export (export.h) from real map PNGs: the container, the metallic-roughness conversion
// texel by texel, and the Khronos glTF validator's verdict on the file.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "flashmat/base/error.h"
#include "flashmat/export/export.h"
#include "flashmat/photo/photo.h"
#include "gltf_validator.h"

namespace flashmat {
namespace {

std::vector<uint8_t> png_of(const cv::Mat& rgb) {
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  std::vector<uint8_t> out;
  cv::imencode(".png", bgr, out);
  return out;
}

uint8_t srgb8(double linear) { return uint8_t(std::lround(linear_to_srgb(float(linear)) * 255)); }

// Left half: a red painted dielectric (diffuse 0.5/0.1/0.1, F0 0.04 grey, rough 0.5); right
// half: gold (F0 1.0/0.78/0.34, black diffuse, rough 0.3). Normals tilt gently along x.
MapPngs two_materials(int w = 32, int h = 16) {
  cv::Mat normal(h, w, CV_8UC3), diffuse(h, w, CV_8UC3), rough(h, w, CV_8UC3), spec(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const bool metal = x >= w / 2;
      normal.at<cv::Vec3b>(y, x) = {uint8_t(128 + (x % 8) * 4), 128, 250};
      diffuse.at<cv::Vec3b>(y, x) =
          metal ? cv::Vec3b(0, 0, 0) : cv::Vec3b(srgb8(0.5), srgb8(0.1), srgb8(0.1));
      const uint8_t r = metal ? 77 : 128;
      rough.at<cv::Vec3b>(y, x) = {r, r, r};
      spec.at<cv::Vec3b>(y, x) = metal ? cv::Vec3b(255, srgb8(0.78), srgb8(0.34))
                                       : cv::Vec3b(srgb8(0.04), srgb8(0.04), srgb8(0.04));
    }
  return {png_of(normal), png_of(diffuse), png_of(rough), png_of(spec)};
}

uint32_t u32(const std::vector<uint8_t>& b, size_t at) {
  uint32_t v;
  std::memcpy(&v, b.data() + at, 4);
  return v;
}

struct Glb {
  nlohmann::json gltf;
  std::vector<uint8_t> bin;
  cv::Mat image(int index) const {  // RGB
    const auto& view = gltf["bufferViews"][int(gltf["images"][index]["bufferView"])];
    const size_t off = view["byteOffset"], len = view["byteLength"];
    cv::Mat bgr = cv::imdecode(std::vector<uint8_t>(bin.begin() + off, bin.begin() + off + len),
                               cv::IMREAD_COLOR);
    cv::Mat rgb;
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
    return rgb;
  }
};

Glb parse(const std::vector<uint8_t>& glb) {
  EXPECT_EQ(u32(glb, 0), 0x46546C67u);  // "glTF"
  EXPECT_EQ(u32(glb, 4), 2u);
  EXPECT_EQ(u32(glb, 8), glb.size());
  const uint32_t json_len = u32(glb, 12);
  EXPECT_EQ(u32(glb, 16), 0x4E4F534Au);
  EXPECT_EQ(json_len % 4, 0u);
  Glb out;
  out.gltf = nlohmann::json::parse(glb.begin() + 20, glb.begin() + 20 + json_len);
  const size_t bin_at = 20 + json_len;
  EXPECT_EQ(u32(glb, bin_at + 4), 0x004E4942u);
  out.bin.assign(glb.begin() + bin_at + 8, glb.begin() + bin_at + 8 + u32(glb, bin_at));
  return out;
}

TEST(GlbExport, MetalAndDielectricBecomeMetallicRoughness) {
  const Glb glb = parse(export_glb(two_materials()));
  const auto& material = glb.gltf["materials"][0];
  const auto& pbr = material["pbrMetallicRoughness"];
  const cv::Mat base = glb.image(pbr["baseColorTexture"]["index"]);
  const cv::Mat mr = glb.image(pbr["metallicRoughnessTexture"]["index"]);
  ASSERT_EQ(base.cols, 32);
  // Dielectric texel: metallic 0, its diffuse as base colour, roughness kept.
  EXPECT_EQ(mr.at<cv::Vec3b>(4, 3)[2], 0);
  EXPECT_EQ(mr.at<cv::Vec3b>(4, 3)[1], 128);
  EXPECT_NEAR(base.at<cv::Vec3b>(4, 3)[0], srgb8(0.5), 1);
  // Gold texel: metallic 1, its F0 as base colour.
  EXPECT_EQ(mr.at<cv::Vec3b>(4, 28)[2], 255);
  EXPECT_EQ(mr.at<cv::Vec3b>(4, 28)[1], 77);
  EXPECT_NEAR(base.at<cv::Vec3b>(4, 28)[1], srgb8(0.78), 1);
  // The dielectric F0 of 0.04 is specularColor 1 under KHR_materials_specular.
  const auto& specular = material["extensions"]["KHR_materials_specular"];
  const double factor = specular["specularColorFactor"][0];
  const cv::Mat spec = glb.image(specular["specularColorTexture"]["index"]);
  EXPECT_NEAR(srgb_to_linear(spec.at<cv::Vec3b>(4, 3)[0] / 255.f) * factor, 1.0, 0.05);
  EXPECT_EQ(glb.gltf["extensionsUsed"][0], "KHR_materials_specular");
  // The normal map is embedded as stored.
  EXPECT_EQ(glb.image(material["normalTexture"]["index"]).at<cv::Vec3b>(0, 3)[0], 128 + 12);
}

TEST(GlbExport, MetalnessRule) {
  const float grey4[3] = {0.04f, 0.04f, 0.04f}, red[3] = {0.5f, 0.1f, 0.1f}, black[3] = {0, 0, 0};
  const float gold[3] = {1.0f, 0.78f, 0.34f}, bright_glaze[3] = {0.09f, 0.09f, 0.09f};
  EXPECT_EQ(metalness(grey4, red), 0.0);
  EXPECT_EQ(metalness(bright_glaze, black), 0.0);  // a glossy black dielectric stays one
  EXPECT_EQ(metalness(gold, black), 1.0);
  EXPECT_LT(metalness(gold, gold), 0.5);  // as bright a diffuse: not a metal's regime
}

TEST(GlbExport, BadMapsAreRefused) {
  MapPngs maps = two_materials();
  maps.roughness = {1, 2, 3};
  EXPECT_THROW(export_glb(maps), Error);
  MapPngs sizes = two_materials();
  sizes.specular = two_materials(16, 16).specular;
  EXPECT_THROW(export_glb(sizes), Error);
}

TEST(GlbExport, TheKhronosValidatorFindsNoError) {
  ASSERT_TRUE(std::filesystem::exists(std::string(FLASHMAT_SOURCE_DIR) +
                                      "/tools/gltf/node_modules/gltf-validator"))
      << "the validator is missing: npm ci --prefix tools/gltf (deploy/install-deps.sh does it)";
  const std::string path = std::string(FLASHMAT_BINARY_DIR) + "/export_test.glb";
  const std::vector<uint8_t> glb = export_glb(two_materials(64, 64));
  std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(glb.data()), glb.size());
  const test::ValidatorReport report = test::validate_gltf(path);
  EXPECT_EQ(report.exit_code, 0) << report.text;
  EXPECT_NE(report.text.find(": 0 errors, 0 warnings"), std::string::npos) << report.text;
}

}  // namespace
}  // namespace flashmat
