// The web app in a real browser (issue 17): Debian's chromium, headless, driven by
// tools/web/browser_test.mjs (puppeteer-core) against a real flashmat-server with the real
// network and an API key. This test makes the photos, starts the server, runs the script
// and asserts on what it found. FLASHMAT_WEB_SCREENSHOTS=DIR keeps the page screenshots
// (docs/img/web-*.png were made so).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "../photo/heic_encode.h"
#include "test_support.h"

namespace flashmat::test {
namespace {

const std::string kChromium = "/usr/bin/chromium";
const std::string kScript = std::string(FLASHMAT_SOURCE_DIR) + "/tools/web/browser_test.mjs";

// A woven-looking flash photo: a stitch pattern under a bright central highlight, so the maps
// have relief and the relit frames visibly change with the light.
cv::Mat woven_photo(int width, int height) {
  cv::Mat img(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      double dx = (x - width / 2.0) / width, dy = (y - height / 2.0) / height;
      double spot = 110.0 * std::exp(-(dx * dx + dy * dy) * 12.0);
      double stitch = std::sin(x * 0.35) * std::sin(y * 0.22 + 0.8 * std::sin(x * 0.05));
      for (int c = 0; c < 3; ++c) {
        double v = 55 + 18 * c + 35 * stitch + spot;
        img.at<cv::Vec3b>(y, x)[c] = static_cast<uint8_t>(std::clamp(v, 0.0, 255.0));
      }
    }
  return img;
}

TEST(WebApp, CaptureGalleryAndRelightInChromium) {
  ASSERT_TRUE(fsys::exists(kChromium))
      << "chromium is missing: deploy/install-deps.sh installs it (the browser tests need it)";
  ASSERT_TRUE(fsys::exists(std::string(FLASHMAT_SOURCE_DIR) +
                           "/tools/web/node_modules/puppeteer-core"))
      << "tools/web has no node_modules: deploy/install-deps.sh runs npm ci there";
  TempDir dir;
  std::string db = dir / "web.db";
  auto created = run_process(
      {binary("server/flashmat-server"), "keys", "create", "browser", "--db", db}, dir);
  ASSERT_EQ(created.code, 0) << created.err;
  std::string key = created.out.substr(0, created.out.find('\n'));

  cv::Mat photo = woven_photo(800, 600);
  write_file(dir / "woven.jpg", encode(photo, ".jpg"));
  std::vector<uint8_t> heic = encode_heic(photo(cv::Rect(100, 0, 600, 600)).clone());
  write_file(dir / "woven.heic", std::string(heic.begin(), heic.end()));
  write_file(dir / "junk.jpg", "this is not a photo, whatever its name says\n");

  ServerProcess server(dir, db,
                       {"--engine", "torch", "--workers", "1", "--threads", "2", "--symmetries", "1"});
  const char* shots = std::getenv("FLASHMAT_WEB_SCREENSHOTS");
  std::vector<std::string> argv = {"/usr/bin/node", kScript, "--base", server.url(), "--key", key,
                                   "--photo", dir / "woven.jpg", "--heic", dir / "woven.heic",
                                   "--junk", dir / "junk.jpg"};
  if (shots) argv.insert(argv.end(), {"--screenshots", shots});
  auto run = run_process(argv, dir, {}, std::chrono::seconds(400));
  json f;
  try {
    f = json::parse(run.out);
  } catch (const std::exception&) {
    FAIL() << "browser_test.mjs printed no JSON (exit " << run.code << "):\n" << run.out << run.err;
  }
  ASSERT_TRUE(f["ok"].get<bool>()) << f.dump(2) << "\n" << run.err;

  // The key: asked for once, kept in the browser, never in a URL.
  EXPECT_TRUE(f["key_dialog_shown"].get<bool>());
  EXPECT_TRUE(f["key_stored"].get<bool>());
  EXPECT_TRUE(f["key_in_url"].empty()) << f["key_in_url"].dump();
  EXPECT_EQ(f["root_redirects_to"], "/app");

  // Both photos, JPEG and HEIC, went through the page to maps; the gallery lists them newest first.
  std::string jpeg_id = f["captures"]["jpeg"], heic_id = f["captures"]["heic"];
  auto c = server.client();
  c.set_bearer_token_auth(key);
  for (const std::string& id : {jpeg_id, heic_id}) {
    auto r = c.Get(("/v1/captures/" + id).c_str());
    ASSERT_TRUE(r && r->status == 200) << id;
    EXPECT_EQ(body_json(r)["state"], "done") << id;
  }
  json heic_capture = body_json(c.Get(("/v1/captures/" + heic_id).c_str()));
  EXPECT_EQ(heic_capture["photo"]["format"], "heif");
  EXPECT_EQ(heic_capture["params"]["name"], "woven.heic");  // the page names captures by file
  // Refinement was asked for on the capture page; the material page says what it did.
  EXPECT_EQ(heic_capture["params"]["refine"], 28);
  ASSERT_TRUE(heic_capture.contains("refinement")) << heic_capture.dump(2);
  ASSERT_TRUE(f["refinement_text"].is_string()) << f.dump(2);
  EXPECT_EQ(f["refinement_text"].get<std::string>().rfind("Refined against the photo", 0), 0u)
      << f["refinement_text"];
  EXPECT_EQ(body_json(c.Get(("/v1/captures/" + jpeg_id).c_str()))["params"]["refine"], 0);
  EXPECT_EQ(f["gallery_names"][0], "woven.heic");
  // Paging a capture at a time walks the same order.
  EXPECT_EQ(f["gallery_pages"], json({{heic_id}, {jpeg_id}}));
  ASSERT_GE(f["gallery_ids"].size(), 2u);
  EXPECT_EQ(f["gallery_ids"][0], heic_id);
  EXPECT_EQ(f["gallery_ids"][1], jpeg_id);

  // The material page shows the photo, the four maps, height and AO.
  EXPECT_EQ(f["maps_shown"], json({"map-input", "map-normal", "map-diffuse", "map-roughness",
                                   "map-specular", "map-height", "map-ao"}));
  // The viewer renders what the server renders, for three lights (the bar: RMSE 0.02).
  ASSERT_EQ(f["rmse"].size(), 3u);
  for (const auto& m : f["rmse"]) {
    ASSERT_TRUE(m.contains("rmse")) << m.dump();
    EXPECT_LT(m["rmse"].get<double>(), 0.02) << m.dump();
    EXPECT_GT(m["mean"].get<double>(), 0.02) << "a black frame matches nothing: " << m.dump();
  }
  // The light follows the mouse and a finger, and the frame changes with it.
  EXPECT_NE(f["drag"]["light_a"], f["drag"]["light_b"]);
  EXPECT_GT(f["drag"]["mean_abs_change"].get<double>(), 0.005);
  EXPECT_GT(f["phone"]["tap_change"].get<double>(), 0.005);
  EXPECT_GT(f["phone"]["tap_light"][0].get<double>(), 0.3);  // tapped right of centre
  EXPECT_EQ(f["tiles"], 3);
  // The PNG-set exports at 8 bits, then at 16 with the box ticked: the API's query and the
  // file name export_file_name gives.
  EXPECT_EQ(f["exports"]["saved_as"], json({jpeg_id + "-unreal.zip", jpeg_id + "-unreal-16bit.zip"}))
      << f["exports"].dump();
  ASSERT_EQ(f["exports"]["requests"].size(), 2u) << f["exports"].dump();
  EXPECT_EQ(f["exports"]["requests"][0]["query"], "?format=unreal");
  EXPECT_EQ(f["exports"]["requests"][1]["query"], "?format=unreal&bits=16");
  for (const auto& r : f["exports"]["requests"]) {
    EXPECT_EQ(r["status"], 200) << r.dump();
    EXPECT_EQ(r["type"], "application/zip") << r.dump();
  }
  // Phones: the camera can be chosen, and nothing is wider than the screen.
  EXPECT_EQ(f["phone"]["capture_input"]["capture"], "environment");
  EXPECT_FALSE(f["phone"]["horizontal_overflow"].get<bool>());
  EXPECT_FALSE(f["phone"]["horizontal_overflow_material"].get<bool>());
  // A bad file shows the API's problem, as it says it.
  std::string problem = f["junk_problem"];
  EXPECT_NE(problem.find("Not an image"), std::string::npos) << problem;
  EXPECT_NE(problem.find("415"), std::string::npos) << problem;
  // No script error and no unexpected failed request on any page.
  EXPECT_TRUE(f["console_errors"].empty()) << f["console_errors"].dump(2);
  // Measured, not asserted (timing here is noisy): docs/benchmarks.md has the numbers.
  std::cout << "[ web ] page load to first relit frame: " << f["first_frame_ms"] << " ms; RMSE "
            << f["rmse"][0]["rmse"] << ", " << f["rmse"][1]["rmse"] << ", " << f["rmse"][2]["rmse"]
            << std::endl;
}

}  // namespace
}  // namespace flashmat::test
