// Blender (Debian's `blender`, background mode, its own glTF importer) opens the server's glb
// export: the maps are wired into a Principled BSDF, and a Cycles render of the capture's flash
// view (tools/blender/check_glb.py) looks like the server's own flash preview (issue 16).
#include <cmath>
#include <fstream>
#include <iostream>
#include <memory>

#include "flashmat/photo/photo.h"  // srgb_to_linear
#include "test_support.h"

namespace flashmat::test {
namespace {

const char* kBlender = "/usr/bin/blender";

// Linear luminance per pixel of an 8-bit sRGB PNG (BGR as OpenCV decodes it).
std::vector<double> linear_luminance(const std::string& png_bytes, int* side) {
  cv::Mat img = decode(png_bytes);
  EXPECT_FALSE(img.empty());
  EXPECT_EQ(img.depth(), CV_8U);
  *side = img.cols;
  std::vector<double> out;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const auto px = img.at<cv::Vec3b>(y, x);
      out.push_back(0.0722 * srgb_to_linear(px[0] / 255.0) +
                    0.7152 * srgb_to_linear(px[1] / 255.0) +
                    0.2126 * srgb_to_linear(px[2] / 255.0));
    }
  return out;
}

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / v.size();
}

double correlation(const std::vector<double>& a, const std::vector<double>& b) {
  const double ma = mean(a), mb = mean(b);
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < a.size() && i < b.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  return sab / std::sqrt(saa * sbb + 1e-30);
}

TEST(BlenderImport, GlbExportRendersLikeTheServersFlashPreview) {
  ASSERT_TRUE(fsys::exists(kBlender)) << "no Blender: deploy/install-deps.sh installs blender";
  // The real network (the shipped model) and core's GGX previews, as a user's server runs.
  TempDir dir;
  std::unique_ptr<ServerProcess> server;
  try {
    server = std::make_unique<ServerProcess>(
        dir, dir / "captures.db",
        std::vector<std::string>{"--engine", "torch", "--model",
                                 std::string(FLASHMAT_SOURCE_DIR) + "/models/default.safetensors",
                                 "--workers", "1", "--threads", "2", "--symmetries", "1"});
  } catch (const std::runtime_error& e) {
    if (std::string(e.what()).find("no torch engine") != std::string::npos)
      GTEST_SKIP() << "this build has no torch engine";
    throw;
  }
  auto c = server->client();
  const std::string id = body_json(upload(c, jpeg_photo(11))).at("id");
  ASSERT_EQ(wait_capture(c, id, std::chrono::seconds(180))["state"], "done");
  auto glb = c.Get(proto::export_path(id, "glb").c_str());
  auto preview = c.Get(proto::preview_path(id, "flash").c_str());
  ASSERT_TRUE(glb && preview);
  ASSERT_EQ(glb->status, 200) << glb->body;
  ASSERT_EQ(preview->status, 200) << preview->body;

  int side = 0;
  const std::vector<double> server_lum = linear_luminance(preview->body, &side);
  ASSERT_GT(side, 0);

  write_file(dir / "capture.glb", glb->body);
  // Blender writes its user configuration under HOME; keep it inside the test folder.
  auto run = run_process({kBlender, "-b", "--factory-startup", "--python-exit-code", "3", "-P",
                          std::string(FLASHMAT_SOURCE_DIR) + "/tools/blender/check_glb.py", "--",
                          dir / "capture.glb", dir / "blender.png", std::to_string(side), "64"},
                         dir, {"HOME=" + dir.path().string()}, std::chrono::seconds(300));
  ASSERT_EQ(run.code, 0) << run.out << run.err;
  const auto at = run.out.find("flashmat-blender: ");
  ASSERT_NE(at, std::string::npos) << run.out;
  const json found = json::parse(run.out.substr(at + 18, run.out.find('\n', at) - at - 18));

  // The importer wired every map: base colour, metallic and roughness from the packed texture,
  // the normal map through a Normal Map node, and the dielectric specular.
  EXPECT_EQ(found["wired"]["Base Color"], "baseColor") << found.dump();
  EXPECT_EQ(found["wired"]["Metallic"], "metallicRoughness") << found.dump();
  EXPECT_EQ(found["wired"]["Roughness"], "metallicRoughness") << found.dump();
  EXPECT_EQ(found["wired"]["Normal"], "normal") << found.dump();
  EXPECT_TRUE(found["wired"]["Specular"].is_string()) << found.dump();
  EXPECT_TRUE(found["normal_map_node"].get<bool>()) << found.dump();
  EXPECT_NEAR(found["plane_side_m"].get<double>(), 1.0, 1e-4);
  // The flash calibration agrees with core's definition of the flash to Cycles' noise.
  EXPECT_NEAR(found["calibration"].get<double>(), 1.0, 0.05) << found.dump();

  int blender_side = 0;
  std::string blender_png;
  {
    std::ifstream in(dir / "blender.png", std::ios::binary);
    blender_png.assign(std::istreambuf_iterator<char>(in), {});
  }
  const std::vector<double> blender_lum = linear_luminance(blender_png, &blender_side);
  ASSERT_EQ(blender_side, side);
  // Blender's Principled BSDF is not core's GGX (its own diffuse and Fresnel), so the frames are
  // close, not equal: the mean within 15 %, the picture the same one (orientation, maps).
  const double m_server = mean(server_lum), m_blender = mean(blender_lum);
  EXPECT_NEAR(m_blender / m_server, 1.0, 0.15) << "server " << m_server << " blender " << m_blender;
  EXPECT_GT(correlation(server_lum, blender_lum), 0.8);
  std::cout << "blender/server mean " << m_blender / m_server << ", correlation "
            << correlation(server_lum, blender_lum) << "\n";
}

}  // namespace
}  // namespace flashmat::test
