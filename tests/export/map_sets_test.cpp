// Map sets for MaterialX, Unreal, Unity and Blender (export.h): names, channel packing and
// colour-space tags checked texel by texel on maps with a metal half and a dielectric half;
// the MaterialX document checked by xmllint and against the files it names.
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstdio>
#include <functional>
#include <set>
#include <fstream>
#include <map>
#include <regex>
#include <unistd.h>

#include "flashmat/base/error.h"
#include "flashmat/export/export.h"
#include "flashmat/export/relief.h"

namespace flashmat {
namespace {

std::vector<uint8_t> png_of(const cv::Mat& rgb_or_grey) {
  cv::Mat out = rgb_or_grey;
  if (out.channels() == 3) cv::cvtColor(rgb_or_grey, out, cv::COLOR_RGB2BGR);
  std::vector<uint8_t> bytes;
  cv::imencode(".png", out, bytes);
  return bytes;
}

// 32x32 maps: left half a bright gold metal, right half a dark grey dielectric with a bump.
MapPngs test_maps() {
  cv::Mat normal(32, 32, CV_8UC3), diffuse(32, 32, CV_8UC3), rough(32, 32, CV_8UC1),
      spec(32, 32, CV_8UC3);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      const bool metal = x < 16;
      const double dx = (x - 24) / 4.0;
      normal.at<cv::Vec3b>(y, x) = {uint8_t(128 + 40 * dx / (1 + dx * dx)), 128, 250};
      diffuse.at<cv::Vec3b>(y, x) = metal ? cv::Vec3b(2, 2, 2) : cv::Vec3b(90, 90, 90);
      spec.at<cv::Vec3b>(y, x) = metal ? cv::Vec3b(240, 200, 120) : cv::Vec3b(56, 56, 56);
      rough.at<uint8_t>(y, x) = metal ? 60 : 160;
    }
  return {png_of(normal), png_of(diffuse), png_of(rough), png_of(spec)};
}

std::map<std::string, std::vector<uint8_t>> by_name(const std::vector<ExportFile>& files) {
  std::map<std::string, std::vector<uint8_t>> m;
  for (const auto& f : files) m[f.name] = f.bytes;
  return m;
}

cv::Mat decode(const std::vector<uint8_t>& png) { return cv::imdecode(png, cv::IMREAD_UNCHANGED); }

bool has_chunk(const std::vector<uint8_t>& png, const std::string& type, const std::string& data) {
  const std::string bytes(png.begin(), png.end());
  return bytes.find(type + data) != std::string::npos;
}
const std::string kGammaLinear("\x00\x01\x86\xa0", 4);  // 100000
const std::string kGammaSrgb("\x00\x00\xb1\x8f", 4);    // 45455

TEST(MapSets, UnrealPacksOrmAndFlipsGreen) {
  const MapPngs maps = test_maps();
  auto files = by_name(export_map_set(maps, "unreal", "oak board"));
  ASSERT_EQ(files.size(), 4u);
  for (const char* f : {"T_oak_board_BaseColor.png", "T_oak_board_Normal.png",
                        "T_oak_board_ORM.png", "T_oak_board_Height.png"})
    ASSERT_TRUE(files.count(f)) << f;
  EXPECT_TRUE(has_chunk(files["T_oak_board_BaseColor.png"], "sRGB", std::string(1, '\0')));
  EXPECT_TRUE(has_chunk(files["T_oak_board_BaseColor.png"], "gAMA", kGammaSrgb));
  EXPECT_TRUE(has_chunk(files["T_oak_board_ORM.png"], "gAMA", kGammaLinear));
  EXPECT_FALSE(has_chunk(files["T_oak_board_ORM.png"], "sRGB", ""));
  cv::Mat orm = decode(files["T_oak_board_ORM.png"]);  // BGR: B = metal, G = rough, R = AO
  const cv::Vec3b metal = orm.at<cv::Vec3b>(10, 4), dielectric = orm.at<cv::Vec3b>(10, 28);
  EXPECT_EQ(metal[0], 255);
  EXPECT_EQ(dielectric[0], 0);
  EXPECT_EQ(metal[1], 60);
  EXPECT_EQ(dielectric[1], 160);
  cv::Mat ao = decode(ambient_occlusion_png(maps.normal));
  EXPECT_EQ(orm.at<cv::Vec3b>(10, 28)[2], ao.at<uint8_t>(10, 28));
  // DirectX normals: green is 255 - OpenGL's.
  cv::Mat dx = decode(files["T_oak_board_Normal.png"]), gl = decode(maps.normal);
  EXPECT_EQ(dx.at<cv::Vec3b>(5, 5)[1], 255 - gl.at<cv::Vec3b>(5, 5)[1]);
  EXPECT_EQ(dx.at<cv::Vec3b>(5, 5)[2], gl.at<cv::Vec3b>(5, 5)[2]);
  EXPECT_EQ(decode(files["T_oak_board_Height.png"]).type(), CV_16UC1);
  // Base colour: the metal's F0, the dielectric's diffuse.
  cv::Mat base = decode(files["T_oak_board_BaseColor.png"]);
  EXPECT_EQ(base.at<cv::Vec3b>(10, 4), cv::Vec3b(120, 200, 240));  // BGR of (240, 200, 120)
  EXPECT_EQ(base.at<cv::Vec3b>(10, 28), cv::Vec3b(90, 90, 90));
}

TEST(MapSets, UnityKeepsSmoothnessInAlpha) {
  auto files = by_name(export_map_set(test_maps(), "unity", "tile"));
  for (const char* f : {"tile_Albedo.png", "tile_MetallicSmoothness.png", "tile_Normal.png",
                        "tile_Occlusion.png", "tile_Height.png"})
    ASSERT_TRUE(files.count(f)) << f;
  cv::Mat ms = decode(files["tile_MetallicSmoothness.png"]);
  ASSERT_EQ(ms.channels(), 4);
  EXPECT_EQ(ms.at<cv::Vec4b>(3, 3), cv::Vec4b(255, 255, 255, 255 - 60));
  EXPECT_EQ(ms.at<cv::Vec4b>(3, 30), cv::Vec4b(0, 0, 0, 255 - 160));
  EXPECT_EQ(decode(files["tile_Normal.png"]).at<cv::Vec3b>(5, 5), decode(test_maps().normal).at<cv::Vec3b>(5, 5));
}

TEST(MapSets, BlenderHasSeparateMaps) {
  auto files = by_name(export_map_set(test_maps(), "blender", "x"));
  for (const char* f : {"base_color.png", "metallic.png", "roughness.png", "normal.png",
                        "specular.png", "ao.png", "height.png"})
    ASSERT_TRUE(files.count(f)) << f;
  EXPECT_EQ(decode(files["metallic.png"]).at<uint8_t>(0, 0), 255);
  EXPECT_EQ(decode(files["roughness.png"]).at<uint8_t>(0, 31), 160);
  EXPECT_TRUE(has_chunk(files["specular.png"], "sRGB", std::string(1, '\0')));
}

TEST(MapSets, MaterialXDocumentIsWellFormedAndNamesItsFiles) {
  auto list = export_map_set(test_maps(), "mtlx", "oak");
  auto files = by_name(list);
  ASSERT_TRUE(files.count("oak.mtlx"));
  const std::string doc(files["oak.mtlx"].begin(), files["oak.mtlx"].end());
  EXPECT_NE(doc.find("<standard_surface name=\"SR_oak\" type=\"surfaceshader\">"), std::string::npos);
  EXPECT_NE(doc.find("<surfacematerial name=\"M_oak\" type=\"material\">"), std::string::npos);
  EXPECT_NE(doc.find("name=\"specular_IOR\" type=\"float\" value=\"1.5\""), std::string::npos);
  std::regex file_re("value=\"([a-z_]+\\.png)\"");
  int referenced = 0;
  for (auto it = std::sregex_iterator(doc.begin(), doc.end(), file_re); it != std::sregex_iterator(); ++it) {
    EXPECT_TRUE(files.count((*it)[1].str())) << (*it)[1].str();
    ++referenced;
  }
  EXPECT_EQ(referenced, 5);
  // xmllint (libxml2-utils) parses it: well-formed XML.
  char path[] = "/tmp/flashmat-mtlx-XXXXXX";
  int fd = mkstemp(path);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(write(fd, doc.data(), doc.size()), ssize_t(doc.size()));
  close(fd);
  const std::string command = std::string("/usr/bin/xmllint --noout ") + path + " 2>&1";
  FILE* p = popen(command.c_str(), "r");
  ASSERT_NE(p, nullptr);
  char buf[512];
  std::string out;
  while (fgets(buf, sizeof buf, p)) out += buf;
  const int rc = pclose(p);
  std::remove(path);
  EXPECT_EQ(rc, 0) << out;
}

TEST(MapSets, UnknownFormatsAndBadMapsAreTypedErrors) {
  try {
    export_map_set(test_maps(), "fbx", "x");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kInvalidArgument);
  }
  MapPngs bad = test_maps();
  bad.roughness = {1, 2, 3};
  try {
    export_map_set(bad, "unity", "x");
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kCorruptImage);
  }
}

// Full-precision maps: a smooth ramp of roughness and a gentle tilt, finer than 8 bits.
MapFloats ramp_maps(int w = 64, int h = 32) {
  MapFloats m;
  m.width = w;
  m.height = h;
  m.planes.assign(size_t(10) * w * h, 0.f);
  const size_t n = size_t(w) * h;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const size_t i = size_t(y) * w + x;
      const float tilt = 0.02f * std::sin(0.3f * x);
      m.planes[0 * n + i] = 0.5f + 0.5f * tilt;
      const float tilt_y = 0.002f * (y + 1);  // never exactly 0.5 encoded: no rounding tie
      m.planes[1 * n + i] = 0.5f + 0.5f * tilt_y;
      m.planes[2 * n + i] = 0.5f + 0.5f * std::sqrt(1 - tilt * tilt - tilt_y * tilt_y);
      for (int c = 0; c < 3; ++c) m.planes[(3 + c) * n + i] = 0.2f + 0.001f * x;
      m.planes[6 * n + i] = 0.3f + 0.2f * x / w;  // 0.3 .. 0.5: ~51 levels at 8 bits
      for (int c = 0; c < 3; ++c) m.planes[(7 + c) * n + i] = 0.04f;
    }
  return m;
}

TEST(MapSets, SixteenBitSetsKeepWhatEightBitsRoundAway) {
  const MapFloats maps = ramp_maps();
  for (const auto& format : map_set_formats()) {
    for (const auto& f : export_map_set(maps, format, "ramp", 16)) {
      if (f.name.size() < 4 || f.name.substr(f.name.size() - 4) != ".png") continue;
      cv::Mat m = decode(f.bytes);
      EXPECT_EQ(m.depth(), CV_16U) << format << " " << f.name;
      const bool colour = f.name.find("ase") != std::string::npos ||  // base colour
                          f.name.find("Albedo") != std::string::npos ||
                          f.name.find("specular") != std::string::npos;
      EXPECT_EQ(has_chunk(f.bytes, "sRGB", std::string(1, '\0')), colour) << f.name;
      EXPECT_TRUE(has_chunk(f.bytes, "gAMA", colour ? kGammaSrgb : kGammaLinear)) << f.name;
    }
  }
  auto sixteen = by_name(export_map_set(maps, "blender", "ramp", 16));
  auto eight = by_name(export_map_set(maps, "blender", "ramp", 8));
  cv::Mat r16 = decode(sixteen["roughness.png"]), r8 = decode(eight["roughness.png"]);
  ASSERT_EQ(r16.type(), CV_16UC1);
  ASSERT_EQ(r8.type(), CV_8UC1);
  std::set<int> levels16, levels8;
  for (int x = 0; x < 64; ++x) {
    const double want = 0.3 + 0.2 * x / 64;
    EXPECT_NEAR(r16.at<uint16_t>(0, x) / 65535.0, want, 0.6 / 65535) << x;
    EXPECT_NEAR(r8.at<uint8_t>(0, x) / 255.0, want, 0.6 / 255) << x;
    levels16.insert(r16.at<uint16_t>(0, x));
    levels8.insert(r8.at<uint8_t>(0, x));
  }
  EXPECT_EQ(levels16.size(), 64u);  // every texel its own value
  EXPECT_LT(levels8.size(), 60u);
  // The normals' DirectX flip holds at 16 bits too: green is 65535 - OpenGL's.
  auto unreal = by_name(export_map_set(maps, "unreal", "ramp", 16));
  cv::Mat dx = decode(unreal["T_ramp_Normal.png"]), gl = decode(sixteen["normal.png"]);
  using Texel16 = cv::Vec<uint16_t, 3>;
  EXPECT_EQ(dx.at<Texel16>(3, 7)[1], 65535 - gl.at<Texel16>(3, 7)[1]);
  // Bad depths and malformed planes are typed errors.
  auto code = [](const std::function<void()>& f) {
    try {
      f();
    } catch (const Error& e) {
      return e.code();
    }
    return ErrorCode::kUnsupported;  // no error at all
  };
  EXPECT_EQ(code([&] { export_map_set(maps, "blender", "x", 12); }), ErrorCode::kInvalidArgument);
  MapFloats short_planes = maps;
  short_planes.planes.resize(9 * 64 * 32);
  EXPECT_EQ(code([&] { export_map_set(short_planes, "unity", "x", 16); }),
            ErrorCode::kInvalidArgument);
}

}  // namespace
}  // namespace flashmat
