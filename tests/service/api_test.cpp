// End to end through a real server (fake engine) and a real HTTP client: upload, wait,
// download, list, delete, ETags, idempotency, deduplication.
#include <sstream>

#include "flashmat/export/relief.h"

#include "../export/gltf_validator.h"
#include "../photo/heic_encode.h"
#include "test_support.h"

namespace flashmat::test {
namespace {

std::string capture_id(const httplib::Result& r) { return body_json(r).at("id"); }

TEST(CaptureApi, UploadWaitDownloadEveryOutput) {
  InProcessServer server;
  auto c = server.client();
  auto r = upload(c, jpeg_photo(1));
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 202) << r->body;
  std::string id = capture_id(r);
  EXPECT_TRUE(proto::valid_capture_id(id));
  EXPECT_EQ(r->get_header_value("Location"), proto::capture_path(id));
  EXPECT_FALSE(r->get_header_value("X-Request-Id").empty());
  EXPECT_EQ(body_json(r)["state"], "queued");
  EXPECT_EQ(body_json(r)["photo"]["format"], "jpeg");
  EXPECT_EQ(body_json(r)["photo"]["width"], 640);

  json done = wait_capture(c, id);
  ASSERT_EQ(done["state"], "done") << done.dump();
  EXPECT_EQ(done["attempts"], 1);
  EXPECT_EQ(done["model_trained"], false);  // the fake engine says so
  for (const char* stage : {"queued", "prepare", "inference", "decode", "encode", "total"})
    EXPECT_TRUE(done["timings_ms"].contains(stage)) << stage;

  for (const auto& m : proto::map_names()) {
    auto png = c.Get(proto::map_path(id, m).c_str());
    ASSERT_TRUE(png);
    ASSERT_EQ(png->status, 200) << m;
    EXPECT_EQ(png->get_header_value("Content-Type"), "image/png");
    cv::Mat img = decode(png->body);
    ASSERT_FALSE(img.empty()) << m;
    EXPECT_EQ(img.cols, 256);
    EXPECT_EQ(img.rows, 256);
    EXPECT_EQ(img.channels(), m == "roughness" ? 1 : 3) << m;
  }
  for (const auto& path :
       {proto::input_path(id), proto::preview_path(id, "flash"), proto::preview_path(id, "raking"),
        proto::preview_path(id, "top"), proto::render_path(id) + "?light=-2,0.5,1&view=0,0,3"}) {
    auto png = c.Get(path.c_str());
    ASSERT_TRUE(png);
    ASSERT_EQ(png->status, 200) << path << " " << png->body;
    EXPECT_EQ(decode(png->body).cols, 256) << path;
  }
  EXPECT_EQ(c.Get(proto::map_path(id, "albedo").c_str())->status, 404);
}

TEST(CaptureApi, MultipartUploadWithFieldsAndLargerResolution) {
  InProcessServer server;
  auto c = server.client();
  // A photo whose crop holds 512 pixels: larger maps take their detail from the photo.
  httplib::MultipartFormDataItems items = {{"photo", png_photo(2, 800, 600), "p.png", "image/png"},
                                           {"resolution", "512", "", ""},
                                           {"fov_degrees", "60", "", ""}};
  auto r = c.Post(proto::captures_path().c_str(), items);
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 202) << r->body;
  json cap = body_json(r);
  EXPECT_EQ(cap["params"]["resolution"], 512);
  EXPECT_EQ(cap["params"]["fov_degrees"], 60.0);
  EXPECT_EQ(cap["photo"]["fov_source"], "fov");
  json done = wait_capture(c, cap["id"]);
  ASSERT_EQ(done["state"], "done");
  auto png = c.Get(proto::map_path(cap["id"], "diffuse").c_str());
  EXPECT_EQ(decode(png->body).cols, 512);
}

// A stored ZIP entry: name and data, CRC checked.
struct ZipEntry {
  std::string name, data;
};

std::vector<ZipEntry> read_stored_zip(const std::string& zip) {
  std::vector<ZipEntry> out;
  size_t pos = 0;
  auto u16 = [&](size_t p) {
    return uint32_t(uint8_t(zip[p])) | uint32_t(uint8_t(zip[p + 1])) << 8;
  };
  auto u32 = [&](size_t p) { return u16(p) | u16(p + 2) << 16; };
  while (pos + 30 <= zip.size() && u32(pos) == 0x04034b50) {
    EXPECT_EQ(u16(pos + 8), 0u);  // stored
    uint32_t crc = u32(pos + 14), size = u32(pos + 18);
    uint32_t name_len = u16(pos + 26), extra = u16(pos + 28);
    ZipEntry e;
    e.name = zip.substr(pos + 30, name_len);
    e.data = zip.substr(pos + 30 + name_len + extra, size);
    EXPECT_EQ(crc32_of(e.data), crc) << e.name;
    out.push_back(e);
    pos += 30 + name_len + extra + size;
  }
  EXPECT_EQ(u32(pos), 0x02014b50u);  // the central directory follows
  EXPECT_EQ(u32(zip.size() - 22), 0x06054b50u);
  EXPECT_EQ(u16(zip.size() - 22 + 10), out.size());
  return out;
}

TEST(CaptureApi, HeicUploadsAreCaptured) {
  InProcessServer server;
  auto c = server.client();
  std::vector<uint8_t> heic = encode_heic(synthetic_image(320, 240, 5), 6);
  ASSERT_FALSE(heic.empty());
  auto r = upload(c, std::string(heic.begin(), heic.end()), "image/heic");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 202) << r->body;
  EXPECT_EQ(body_json(r)["photo"]["format"], "heif");
  EXPECT_EQ(body_json(r)["photo"]["width"], 240);  // its own rotation applied
  EXPECT_EQ(body_json(r)["photo"]["height"], 320);
  EXPECT_EQ(wait_capture(c, capture_id(r))["state"], "done");
}

TEST(CaptureApi, ExportsAValidGlb) {
  InProcessServer server;
  auto c = server.client();
  std::string id = capture_id(upload(c, jpeg_photo(6)));
  json done = wait_capture(c, id);
  ASSERT_EQ(done["state"], "done");
  EXPECT_EQ(done["links"]["export_glb"], proto::export_path(id, "glb"));
  auto r = c.Get(proto::export_path(id, "glb").c_str());
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "model/gltf-binary");
  EXPECT_NE(r->get_header_value("Content-Disposition").find(id + ".glb"), std::string::npos);
  ASSERT_GT(r->body.size(), 20u);
  EXPECT_EQ(r->body.substr(0, 4), "glTF");
  // The Khronos validator accepts what the server sends.
  TempDir dir;
  const std::string path = (dir.path() / "export.glb").string();
  write_file(path, r->body);
  const ValidatorReport report = validate_gltf(path);
  EXPECT_EQ(report.exit_code, 0) << report.text;
  EXPECT_NE(report.text.find(": 0 errors, 0 warnings"), std::string::npos) << report.text;
  // Conditional GET, an unknown format, a capture that is not done.
  httplib::Headers if_none{{"If-None-Match", r->get_header_value("ETag")}};
  EXPECT_EQ(c.Get(proto::export_path(id, "glb").c_str(), if_none)->status, 304);
  auto obj = c.Get((proto::capture_path(id) + "/export?format=obj").c_str());
  EXPECT_EQ(obj->status, 400);
  EXPECT_EQ(problem_slug(obj), "invalid-parameter");
  EXPECT_EQ(c.Get((proto::capture_path(id) + "/export").c_str())->status, 400);
}

TEST(CaptureApi, ZipHoldsMapsInputAndDescription) {
  InProcessServer server;
  auto c = server.client();
  std::string id = capture_id(upload(c, jpeg_photo(3)));
  ASSERT_EQ(wait_capture(c, id)["state"], "done");
  auto r = c.Get(proto::zip_path(id).c_str());
  ASSERT_EQ(r->status, 200);
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/zip");
  auto entries = read_stored_zip(r->body);
  std::vector<std::string> names;
  for (const auto& e : entries) names.push_back(e.name);
  EXPECT_EQ(names, (std::vector<std::string>{"normal.png", "diffuse.png", "roughness.png",
                                             "specular.png", "input.png", "height.png", "ao.png",
                                             "capture.json"}));
  EXPECT_EQ(entries[1].data, c.Get(proto::map_path(id, "diffuse").c_str())->body);
  EXPECT_EQ(entries[5].data, c.Get(proto::map_path(id, "height").c_str())->body);
  json description = json::parse(entries.back().data);
  EXPECT_EQ(description["id"], id);  // the capture resource, flat (proto::capture_json)
  EXPECT_EQ(description["state"], "done");
  EXPECT_TRUE(description["maps"].contains("normal.png"));
  EXPECT_TRUE(description["maps"].contains("height.png"));
  EXPECT_EQ(description["height_range_plane_units"].size(), 2u);
}

// A stored map PNG as float texels in [0,1] (the encoding as stored).
cv::Mat map_texels(const std::string& png) {
  cv::Mat m = cv::imdecode(std::vector<uint8_t>(png.begin(), png.end()), cv::IMREAD_UNCHANGED), f;
  m.convertTo(f, CV_32F, 1.0 / 255);
  return f;
}

TEST(CaptureApi, TileableCapturesWrapWithoutASeamAndHaveATiledPreview) {
  InProcessServer server;
  auto c = server.client();
  const std::string photo = jpeg_photo(9);  // a gradient: its maps do not tile as they are
  std::string plain = capture_id(upload(c, photo));
  std::string tiled = capture_id(upload(c, photo, "image/jpeg", "?tileable=true"));
  ASSERT_NE(plain, tiled);  // a different request: other maps
  json done = wait_capture(c, tiled);
  ASSERT_EQ(done["state"], "done");
  ASSERT_EQ(wait_capture(c, plain)["state"], "done");
  EXPECT_EQ(done["params"]["tileable"], true);
  for (const char* m : {"normal", "diffuse", "roughness", "specular"}) {
    const double before = seam_ratio(map_texels(c.Get(proto::map_path(plain, m).c_str())->body));
    const double after = seam_ratio(map_texels(c.Get(proto::map_path(tiled, m).c_str())->body));
    EXPECT_LE(after, 1.2) << m << " (the issue's criterion)";
    if (std::string(m) == "diffuse") {
      EXPECT_GT(before, 2.0) << m;
    }
  }
  auto preview = c.Get(proto::preview_path(tiled, "tiled").c_str());
  ASSERT_EQ(preview->status, 200);
  EXPECT_EQ(decode(preview->body).cols, 512);  // 2 x 2 copies of 256 px maps
  EXPECT_EQ(done["links"]["render_tiled"], proto::preview_path(tiled, "tiled"));
}

TEST(CaptureApi, MapSetExportsAreZipsNamedAfterTheCapture) {
  InProcessServer server;
  auto c = server.client();
  std::string id = capture_id(upload(c, jpeg_photo(12), "image/jpeg", "?name=oak%20board"));
  json done = wait_capture(c, id);
  ASSERT_EQ(done["state"], "done");
  const std::map<std::string, std::vector<std::string>> expected = {
      {"mtlx", {"oak_board.mtlx", "base_color.png", "metalness.png", "roughness.png",
                "specular_color.png", "normal.png"}},
      {"unreal", {"T_oak_board_BaseColor.png", "T_oak_board_Normal.png", "T_oak_board_ORM.png",
                  "T_oak_board_Height.png"}},
      {"unity", {"oak_board_Albedo.png", "oak_board_MetallicSmoothness.png",
                 "oak_board_Normal.png", "oak_board_Occlusion.png", "oak_board_Height.png"}},
      {"blender", {"base_color.png", "metallic.png", "roughness.png", "normal.png",
                   "specular.png", "ao.png", "height.png"}}};
  for (const auto& [format, files] : expected) {
    EXPECT_EQ(done["links"]["export_" + format], proto::export_path(id, format));
    auto r = c.Get(proto::export_path(id, format).c_str());
    ASSERT_EQ(r->status, 200) << format << " " << r->body;
    EXPECT_EQ(r->get_header_value("Content-Type"), "application/zip");
    EXPECT_NE(r->get_header_value("Content-Disposition").find(id + "-" + format + ".zip"),
              std::string::npos);
    std::vector<std::string> names;
    for (const auto& e : read_stored_zip(r->body)) names.push_back(e.name);
    EXPECT_EQ(names, files) << format;
    httplib::Headers again = {{"If-None-Match", r->get_header_value("ETag")}};
    EXPECT_EQ(c.Get(proto::export_path(id, format).c_str(), again)->status, 304) << format;
  }
  auto bad = c.Get(proto::export_path(id, "fbx").c_str());
  EXPECT_EQ(bad->status, 400);
  EXPECT_NE(body_json(bad)["detail"].get<std::string>().find("glb, mtlx, unreal, unity, blender"),
            std::string::npos);
}

TEST(CaptureApi, SixteenBitMapSetsComeFromTheStoredPlanes) {
  InProcessServer server;
  auto c = server.client();
  std::string id = capture_id(upload(c, jpeg_photo(13), "image/jpeg", "?name=slate"));
  ASSERT_EQ(wait_capture(c, id)["state"], "done");
  auto r = c.Get(proto::export_path(id, "unity", 16).c_str());
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(proto::export_path(id, "unity", 16), proto::capture_path(id) + "/export?format=unity&bits=16");
  EXPECT_NE(r->get_header_value("Content-Disposition").find(id + "-unity-16bit.zip"),
            std::string::npos);
  auto eight = c.Get(proto::export_path(id, "unity").c_str());
  ASSERT_EQ(eight->status, 200);
  EXPECT_NE(r->get_header_value("ETag"), eight->get_header_value("ETag"));
  std::map<std::string, cv::Mat> sixteen, eight_bit;
  for (const auto& e : read_stored_zip(r->body)) sixteen[e.name] = decode(e.data);
  for (const auto& e : read_stored_zip(eight->body)) eight_bit[e.name] = decode(e.data);
  ASSERT_EQ(sixteen.size(), 5u);
  for (const auto& [name, m] : sixteen) {
    EXPECT_EQ(m.depth(), CV_16U) << name;
    ASSERT_EQ(m.size(), eight_bit[name].size()) << name;
  }
  // The same maps: each 16-bit texel rounds to the 8-bit one (to one level: the 8-bit set is
  // made from 8-bit maps, each already rounded once).
  cv::Mat albedo16 = sixteen["slate_Albedo.png"], albedo8 = eight_bit["slate_Albedo.png"];
  double worst = 0;
  for (int y = 0; y < albedo16.rows; y += 7)
    for (int x = 0; x < albedo16.cols; x += 5)
      for (int k = 0; k < 3; ++k)
        worst = std::max(worst, std::abs(albedo16.at<cv::Vec<uint16_t, 3>>(y, x)[k] / 257.0 -
                                         albedo8.at<cv::Vec3b>(y, x)[k]));
  EXPECT_LE(worst, 1.5);
  httplib::Headers again = {{"If-None-Match", r->get_header_value("ETag")}};
  EXPECT_EQ(c.Get(proto::export_path(id, "unity", 16).c_str(), again)->status, 304);
  // Other depths, 16 bits for glb and a repeated bits are refused, naming the parameter.
  for (const std::string query : {"format=unity&bits=12", "format=glb&bits=16",
                                  "format=unity&bits=016", "format=unity&bits=8&bits=16"}) {
    auto bad = c.Get((proto::capture_path(id) + "/export?" + query).c_str());
    EXPECT_EQ(bad->status, 400) << query;
    EXPECT_EQ(body_json(bad)["parameter"], "bits") << query << bad->body;
  }
  EXPECT_EQ(c.Get((proto::capture_path(id) + "/export?format=unity&bits=8").c_str())->status, 200);
}

TEST(CaptureApi, HeightAndAoAreDerivedFromTheNormals) {
  InProcessServer server;
  auto c = server.client();
  std::string id = capture_id(upload(c, jpeg_photo(8)));
  json done = wait_capture(c, id);
  ASSERT_EQ(done["state"], "done");
  EXPECT_EQ(done["links"]["height"], proto::map_path(id, "height"));
  EXPECT_EQ(done["links"]["ao"], proto::map_path(id, "ao"));
  auto height = c.Get(proto::map_path(id, "height").c_str());
  ASSERT_EQ(height->status, 200) << height->body;
  EXPECT_EQ(height->get_header_value("Content-Type"), "image/png");
  cv::Mat h = cv::imdecode(std::vector<uint8_t>(height->body.begin(), height->body.end()),
                           cv::IMREAD_UNCHANGED);
  EXPECT_EQ(h.type(), CV_16UC1);
  EXPECT_EQ(h.cols, 256);
  std::istringstream range(height->get_header_value("Flashmat-Height-Range"));
  double lo = 1, hi = -1;
  range >> lo >> hi;
  EXPECT_LE(lo, hi) << height->get_header_value("Flashmat-Height-Range");
  auto ao = c.Get(proto::map_path(id, "ao").c_str());
  ASSERT_EQ(ao->status, 200);
  cv::Mat a = decode(ao->body);
  EXPECT_EQ(a.cols, 256);
  // Deterministic, with an ETag that follows the normals: a revalidation is a 304.
  httplib::Headers again = {{"If-None-Match", height->get_header_value("ETag")}};
  EXPECT_EQ(c.Get(proto::map_path(id, "height").c_str(), again)->status, 304);
  EXPECT_NE(height->get_header_value("ETag"), ao->get_header_value("ETag"));
}

TEST(CaptureApi, OutputsHaveStrongEtagsAndAnswer304) {
  InProcessServer server;
  auto c = server.client();
  std::string id = capture_id(upload(c, jpeg_photo(4)));
  ASSERT_EQ(wait_capture(c, id)["state"], "done");
  for (const auto& path : {proto::map_path(id, "normal"), proto::zip_path(id),
                           proto::render_path(id) + "?light=1,1,1"}) {
    auto first = c.Get(path.c_str());
    std::string etag = first->get_header_value("ETag");
    ASSERT_EQ(etag.front(), '"') << path;  // strong: no W/ prefix
    auto again = c.Get(path.c_str(), {{"If-None-Match", "\"other\", " + etag}});
    EXPECT_EQ(again->status, 304) << path;
    EXPECT_TRUE(again->body.empty());
    EXPECT_EQ(c.Get(path.c_str(), {{"If-None-Match", "\"stale\""}})->status, 200) << path;
  }
  // A different light is a different render, with a different tag.
  auto a = c.Get((proto::render_path(id) + "?light=1,1,1").c_str());
  auto b = c.Get((proto::render_path(id) + "?light=-1,1,1").c_str());
  EXPECT_NE(a->get_header_value("ETag"), b->get_header_value("ETag"));
  EXPECT_NE(a->body, b->body);
}

TEST(CaptureApi, DefaultRenderIsTheFlashPreviewAndALightChangesIt) {
  InProcessServer server;
  auto c = server.client();
  std::string id = capture_id(upload(c, jpeg_photo(8)));
  ASSERT_EQ(wait_capture(c, id)["state"], "done");
  // Re-rendered from the stored maps under the capture's own flash: the stored preview.
  auto render = c.Get(proto::render_path(id).c_str());
  auto flash = c.Get(proto::preview_path(id, "flash").c_str());
  ASSERT_EQ(render->status, 200) << render->body;
  ASSERT_EQ(flash->status, 200);
  EXPECT_EQ(render->body, flash->body);
  auto moved = c.Get((proto::render_path(id) + "?light=-2,0,1").c_str());
  ASSERT_EQ(moved->status, 200);
  EXPECT_GT(cv::norm(decode(moved->body), decode(flash->body), cv::NORM_INF), 0.0);
}

TEST(CaptureApi, ListPagesNewestFirstAndDeleteRemovesEverything) {
  InProcessServer server;
  auto c = server.client();
  std::vector<std::string> ids;
  for (int i = 0; i < 3; ++i) ids.push_back(capture_id(upload(c, jpeg_photo(10 + i))));
  auto page1 = body_json(c.Get("/v1/captures?limit=2"));
  ASSERT_EQ(page1["items"].size(), 2u);
  EXPECT_EQ(page1["items"][0]["id"], ids[2]);
  EXPECT_EQ(page1["items"][1]["id"], ids[1]);
  ASSERT_TRUE(page1.contains("next_cursor"));
  auto page2 = body_json(
      c.Get(("/v1/captures?limit=2&cursor=" + page1["next_cursor"].get<std::string>()).c_str()));
  ASSERT_EQ(page2["items"].size(), 1u);
  EXPECT_EQ(page2["items"][0]["id"], ids[0]);
  EXPECT_FALSE(page2.contains("next_cursor"));

  ASSERT_EQ(wait_capture(c, ids[0])["state"], "done");
  EXPECT_EQ(c.Delete(proto::capture_path(ids[0]).c_str())->status, 204);
  EXPECT_EQ(c.Get(proto::capture_path(ids[0]).c_str())->status, 404);
  EXPECT_EQ(c.Get(proto::map_path(ids[0], "normal").c_str())->status, 404);
  EXPECT_EQ(c.Delete(proto::capture_path(ids[0]).c_str())->status, 404);
  EXPECT_EQ(body_json(c.Get("/v1/captures"))["items"].size(), 2u);
}

TEST(CaptureApi, IdempotentRetryReturnsTheSameCapture) {
  InProcessServer server;
  auto c = server.client();
  std::string photo = jpeg_photo(20);
  auto first = upload(c, photo, "image/jpeg", "", {{"Idempotency-Key", "retry-1"}});
  ASSERT_EQ(first->status, 202);
  auto retry = upload(c, photo, "image/jpeg", "", {{"Idempotency-Key", "retry-1"}});
  ASSERT_EQ(retry->status, 202);
  EXPECT_EQ(capture_id(retry), capture_id(first));
  EXPECT_EQ(retry->get_header_value("Idempotent-Replayed"), "true");

  auto other = upload(c, jpeg_photo(21), "image/jpeg", "", {{"Idempotency-Key", "retry-1"}});
  ASSERT_EQ(other->status, 422);
  EXPECT_EQ(problem_slug(other), "idempotency-key-reused");
  auto other_params =
      upload(c, photo, "image/jpeg", "?fov_degrees=40", {{"Idempotency-Key", "retry-1"}});
  EXPECT_EQ(other_params->status, 422);
  EXPECT_EQ(body_json(c.Get("/v1/captures"))["items"].size(), 1u);
}

TEST(CaptureApi, IdempotencyKeyFirstUsedOnADuplicateIsRecorded) {
  InProcessServer server;
  auto c = server.client();
  std::string photo = jpeg_photo(22);
  auto original = upload(c, photo);
  ASSERT_EQ(original->status, 202);
  // The key's first use hits a duplicate (200, the existing capture): it is bound to it.
  auto dup = upload(c, photo, "image/jpeg", "", {{"Idempotency-Key", "dup-1"}});
  ASSERT_EQ(dup->status, 200) << dup->body;
  EXPECT_EQ(capture_id(dup), capture_id(original));
  auto other = upload(c, jpeg_photo(23), "image/jpeg", "", {{"Idempotency-Key", "dup-1"}});
  ASSERT_EQ(other->status, 422) << other->body;
  EXPECT_EQ(problem_slug(other), "idempotency-key-reused");
  auto retry = upload(c, photo, "image/jpeg", "", {{"Idempotency-Key", "dup-1"}});
  EXPECT_EQ(capture_id(retry), capture_id(original));
  EXPECT_EQ(body_json(c.Get("/v1/captures"))["items"].size(), 1u);
}

TEST(CaptureApi, IdenticalPhotoAndParamsAreDeduplicated) {
  InProcessServer server;
  auto c = server.client();
  std::string photo = jpeg_photo(30);
  auto first = upload(c, photo);
  auto again = upload(c, photo);
  ASSERT_EQ(again->status, 200);  // not new work
  EXPECT_EQ(capture_id(again), capture_id(first));
  EXPECT_EQ(again->get_header_value("Location"), proto::capture_path(capture_id(first)));
  // Other parameters are another capture.
  auto wider = upload(c, photo, "image/jpeg", "?fov_degrees=75");
  ASSERT_EQ(wider->status, 202);
  EXPECT_NE(capture_id(wider), capture_id(first));
}

TEST(CaptureApi, HealthReadinessMetricsAndOwnDocument) {
  InProcessServer server;
  auto c = server.client();
  EXPECT_EQ(body_json(c.Get("/healthz"))["status"], "ok");
  auto ready = c.Get("/readyz");
  ASSERT_EQ(ready->status, 200);
  auto r = body_json(ready).get<proto::Readiness>();
  EXPECT_TRUE(r.ready);
  EXPECT_TRUE(r.model_loaded);
  EXPECT_FALSE(r.model_trained);  // a fake engine is never "trained"
  EXPECT_TRUE(r.db_writable);
  EXPECT_EQ(r.queue_capacity, 64);

  std::string id = capture_id(upload(c, jpeg_photo(40)));
  ASSERT_EQ(wait_capture(c, id)["state"], "done");
  c.Get("/v1/captures/cap_aaaaaaaaaaaaaaaaaaaaaaaaaa");
  // A request is counted by the access logger, which runs after its response is sent: the
  // next request (a new connection) may come first. A job is counted just after its capture
  // is stored as done, so a client can see "done" first (a loaded machine shows it).
  std::string m;
  EXPECT_TRUE(wait_for([&] {
    m = c.Get("/metrics")->body;
    return m.find("status=\"404\"") != std::string::npos &&
           m.find("flashmat_jobs_total{outcome=\"done\"} 1") != std::string::npos;
  }));
  EXPECT_NE(m.find("flashmat_http_requests_total{route=\"/v1/captures\",method=\"POST\","
                   "status=\"202\"} 1"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("route=\"/v1/captures/{id}\",method=\"GET\",status=\"404\""), std::string::npos);
  EXPECT_NE(m.find("flashmat_http_request_duration_seconds_bucket{route=\"/v1/captures\","
                   "method=\"POST\",le=\"+Inf\"} 1"),
            std::string::npos);
  EXPECT_NE(m.find("flashmat_capture_stage_duration_seconds_count{stage=\"inference\"} 1"),
            std::string::npos);
  EXPECT_NE(m.find("flashmat_captures{state=\"done\"} 1"), std::string::npos);
  EXPECT_NE(m.find("flashmat_queue_depth 0"), std::string::npos);
  EXPECT_NE(m.find("flashmat_jobs_total{outcome=\"done\"} 1"), std::string::npos);

  auto doc = c.Get("/v1/openapi.yaml");
  ASSERT_EQ(doc->status, 200);
  EXPECT_EQ(doc->body, proto::openapi_yaml());
}

TEST(CaptureApi, AccessLogHasRequestIdsAndTimings) {
  InProcessServer server;
  auto c = server.client();
  auto r = c.Get("/healthz", {{"X-Request-Id", "test-req-42"}});
  EXPECT_EQ(r->get_header_value("X-Request-Id"), "test-req-42");
  // An id we would not log verbatim is replaced.
  auto bad = c.Get("/healthz", {{"X-Request-Id", "bad id with spaces"}});
  EXPECT_NE(bad->get_header_value("X-Request-Id"), "bad id with spaces");
  bool found = false;
  ASSERT_TRUE(wait_for([&] {
    for (const auto& e : server.log())
      if (e.value("event", "") == "request" && e.value("request_id", "") == "test-req-42") {
        found = true;
        EXPECT_EQ(e["route"], "/healthz");
        EXPECT_EQ(e["status"], 200);
        EXPECT_TRUE(e.contains("duration_ms"));
      }
    return found;
  }));
  // Uploads are read through a content reader: their body size is logged all the same.
  std::string photo = jpeg_photo(24);
  auto up =
      c.Post(proto::captures_path().c_str(), {{"X-Request-Id", "upload-7"}}, photo, "image/jpeg");
  ASSERT_EQ(up->status, 202);
  httplib::MultipartFormDataItems form = {{"photo", photo, "p.jpg", "image/jpeg"},
                                          {"fov_degrees", "45", "", ""}};
  auto multipart = c.Post(proto::captures_path().c_str(), {{"X-Request-Id", "upload-8"}}, form);
  ASSERT_EQ(multipart->status, 202);
  int64_t plain_in = -1, form_in = -1;
  ASSERT_TRUE(wait_for([&] {
    for (const auto& e : server.log()) {
      if (e.value("event", "") != "request") continue;
      if (e.value("request_id", "") == "upload-7") plain_in = e.value("bytes_in", int64_t(-1));
      if (e.value("request_id", "") == "upload-8") form_in = e.value("bytes_in", int64_t(-1));
    }
    return plain_in >= 0 && form_in >= 0;
  }));
  EXPECT_EQ(plain_in, int64_t(photo.size()));
  EXPECT_GT(form_in, int64_t(photo.size()));  // the photo plus the form's framing
}

}  // namespace
}  // namespace flashmat::test
