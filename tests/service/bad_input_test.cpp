// Hostile and broken requests: each gets the documented status and problem type, the server
// keeps serving, and the capture stored before is still there afterwards.
#include "test_support.h"

namespace flashmat::test {
namespace {

class BadInput : public ::testing::Test {
 protected:
  void SetUp() override {
    ServerSetup setup;
    setup.config.max_body_bytes = 1 << 20;
    server_ = std::make_unique<InProcessServer>(setup);
    auto c = server_->client();
    auto r = upload(c, jpeg_photo(1));
    ASSERT_EQ(r->status, 202);
    kept_id_ = body_json(r)["id"];
    ASSERT_EQ(wait_capture(c, kept_id_)["state"], "done");
  }

  // The status and problem type, a problem+json body with a request id, and a server that
  // still answers and still has the earlier capture.
  void expect_problem(const httplib::Result& r, int status, const std::string& slug) {
    ASSERT_TRUE(r) << "no response";
    EXPECT_EQ(r->status, status) << r->body;
    EXPECT_EQ(r->get_header_value("Content-Type"), "application/problem+json") << r->body;
    json p = json::parse(r->body);
    EXPECT_EQ(p["type"], proto::problem_type(slug)) << r->body;
    EXPECT_EQ(p["status"], status);
    EXPECT_FALSE(p.value("detail", "").empty());
    EXPECT_EQ(p["request_id"], r->get_header_value("X-Request-Id"));
    expect_still_serving();
  }

  void expect_still_serving() {
    auto c = server_->client();
    auto health = c.Get("/healthz");
    ASSERT_TRUE(health);
    EXPECT_EQ(health->status, 200);
    auto kept = c.Get(proto::capture_path(kept_id_).c_str());
    ASSERT_TRUE(kept);
    EXPECT_EQ(kept->status, 200);
    EXPECT_EQ(body_json(kept)["state"], "done");
    EXPECT_EQ(c.Get(proto::map_path(kept_id_, "normal").c_str())->status, 200);
  }

  std::unique_ptr<InProcessServer> server_;
  std::string kept_id_;
};

TEST_F(BadInput, EmptyBody) {
  auto c = server_->client();
  expect_problem(upload(c, ""), 400, "empty-input");
}

TEST_F(BadInput, NotAnImage) {
  auto c = server_->client();
  expect_problem(upload(c, "this is not a photo, just text", "image/jpeg"), 415, "not-an-image");
}

TEST_F(BadInput, TruncatedJpeg) {
  auto c = server_->client();
  std::string jpeg = jpeg_photo(2);
  expect_problem(upload(c, jpeg.substr(0, jpeg.size() / 3)), 422, "corrupt-image");
}

TEST_F(BadInput, JpegDeclaringMoreRowsThanItHoldsIsRefused) {
  std::string jpeg = jpeg_photo(8);  // 640x480 of data
  size_t pos = 2;                    // walk the segments to the frame header's height field
  while (pos + 9 < jpeg.size() && uint8_t(jpeg[pos]) == 0xFF &&
         !(uint8_t(jpeg[pos + 1]) >= 0xC0 && uint8_t(jpeg[pos + 1]) <= 0xC2))
    pos += 2 + ((size_t(uint8_t(jpeg[pos + 2])) << 8) | uint8_t(jpeg[pos + 3]));
  ASSERT_LT(pos + 9, jpeg.size());
  jpeg[pos + 5] = char(4000 >> 8);
  jpeg[pos + 6] = char(4000 & 0xFF);
  auto c = server_->client();
  const size_t before = body_json(c.Get("/v1/captures"))["items"].size();
  expect_problem(upload(c, jpeg), 422, "corrupt-image");
  EXPECT_EQ(body_json(c.Get("/v1/captures"))["items"].size(), before);  // nothing stored
}

TEST_F(BadInput, HugeDeclaredDimensions) {
  auto c = server_->client();
  expect_problem(upload(c, png_declaring(100000, 100000), "image/png"), 422, "image-too-large");
}

TEST_F(BadInput, BodyOverTheLimit) {
  auto c = server_->client();
  expect_problem(upload(c, std::string((1 << 20) + 4096, 'x'), "image/jpeg"), 413,
                 "payload-too-large");
}

TEST_F(BadInput, ChunkedUploadIsRefused) {
  auto c = server_->client();
  std::string photo = jpeg_photo(3);
  auto r = chunked_upload(c, photo);
  expect_problem(r, 411, "length-required");
}

TEST_F(BadInput, MissingContentLengthIsRefusedAndTheConnectionClosed) {
  RawResponse r = raw_request(server_->port(),
                              "POST /v1/captures HTTP/1.1\r\nHost: x\r\n"
                              "Content-Type: image/jpeg\r\n\r\nsome bytes that follow");
  EXPECT_EQ(r.status, 411) << r.text;
  EXPECT_NE(r.text.find("urn:flashmat:problem:length-required"), std::string::npos);
  EXPECT_TRUE(r.closed);  // the unread body is never parsed as a request
  expect_still_serving();
}

TEST_F(BadInput, OversizedDeclaredLengthIsRefusedWithoutReadingTheBody) {
  RawResponse r = raw_request(server_->port(),
                              "POST /v1/captures HTTP/1.1\r\nHost: x\r\n"
                              "Content-Type: image/jpeg\r\nContent-Length: 99999999999\r\n\r\n"
                              "GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n");
  EXPECT_EQ(r.status, 413) << r.text;
  EXPECT_TRUE(r.closed);
  // The smuggled request inside the body was not answered.
  EXPECT_EQ(r.text.find("\"status\":\"ok\""), std::string::npos);
  expect_still_serving();
}

TEST_F(BadInput, ConflictingContentLengthsAreRefused) {
  std::string photo = jpeg_photo(7);
  const std::string n = std::to_string(photo.size());
  auto c = server_->client();
  const size_t before = body_json(c.Get("/v1/captures"))["items"].size();
  RawResponse r = raw_request(server_->port(),
                              "POST /v1/captures HTTP/1.1\r\nHost: x\r\n"
                              "Content-Type: image/jpeg\r\nContent-Length: " +
                                  n + "\r\nContent-Length: 5\r\n\r\n" + photo);
  EXPECT_EQ(r.status, 400) << r.text;
  EXPECT_NE(r.text.find("urn:flashmat:problem:bad-request"), std::string::npos) << r.text;
  EXPECT_NE(r.text.find("Content-Length"), std::string::npos) << r.text;
  EXPECT_EQ(body_json(c.Get("/v1/captures"))["items"].size(), before);  // nothing stored
  // The same value twice is one length, not a conflict.
  RawResponse same = raw_request(server_->port(),
                                 "POST /v1/captures HTTP/1.1\r\nHost: x\r\nConnection: close\r\n"
                                 "Content-Type: image/jpeg\r\nContent-Length: " +
                                     n + "\r\nContent-Length: " + n + "\r\n\r\n" + photo);
  EXPECT_EQ(same.status, 202) << same.text;
  expect_still_serving();
}

TEST_F(BadInput, TooManyOrTooLargeHeaderFieldsAre431) {
  std::string many = "GET /healthz HTTP/1.1\r\nHost: x\r\n";
  for (int i = 0; i < 10000; ++i) many += "X-Filler-" + std::to_string(i) + ": y\r\n";
  RawResponse r = raw_request(server_->port(), many + "\r\n");
  EXPECT_EQ(r.status, 431) << r.text.substr(0, 300);
  EXPECT_NE(r.text.find("urn:flashmat:problem:header-fields-too-large"), std::string::npos);
  EXPECT_TRUE(r.closed);
  // Few but large: 20 fields of 4 KiB.
  std::string large = "GET /healthz HTTP/1.1\r\nHost: x\r\n";
  for (int i = 0; i < 20; ++i)
    large += "X-Big-" + std::to_string(i) + ": " + std::string(4000, 'v') + "\r\n";
  RawResponse l = raw_request(server_->port(), large + "\r\n");
  EXPECT_EQ(l.status, 431) << l.text.substr(0, 300);
  // An ordinary request with a few dozen fields is fine.
  std::string normal = "GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n";
  for (int i = 0; i < 40; ++i) normal += "X-Ok-" + std::to_string(i) + ": y\r\n";
  EXPECT_EQ(raw_request(server_->port(), normal + "\r\n").status, 200);
  expect_still_serving();
}

TEST_F(BadInput, CompressedBodyIsRefused) {
  auto c = server_->client();
  auto r = c.Post(proto::captures_path().c_str(), {{"Content-Encoding", "gzip"}}, jpeg_photo(4),
                  "image/jpeg");
  expect_problem(r, 415, "unsupported-content-encoding");
}

TEST_F(BadInput, WrongContentType) {
  auto c = server_->client();
  expect_problem(upload(c, jpeg_photo(5), "text/plain"), 415, "unsupported-media-type");
  expect_problem(upload(c, "a=b", "application/x-www-form-urlencoded"), 415,
                 "unsupported-media-type");
  httplib::MultipartFormDataItems no_photo = {{"resolution", "256", "", ""}};
  expect_problem(c.Post(proto::captures_path().c_str(), no_photo), 400, "empty-input");
}

TEST_F(BadInput, BadParameters) {
  auto c = server_->client();
  std::string photo = jpeg_photo(6);
  struct Case {
    std::string query, parameter;
  };
  for (const Case& k :
       {Case{"?fov_degrees=abc", "fov_degrees"}, Case{"?fov_degrees=500", "fov_degrees"},
        Case{"?resolution=300", "resolution"}, Case{"?resolution=4096", "resolution"},
        Case{"?linear=maybe", "linear"}, Case{"?fov=50", "fov"},
        Case{"?fov_degrees=50&focal_length_35mm=26", "fov_degrees"}}) {
    auto r = upload(c, photo, "image/jpeg", k.query);
    expect_problem(r, 400, "invalid-parameter");
    EXPECT_EQ(body_json(r).value("parameter", ""), k.parameter) << k.query;
  }
  auto bad_key = upload(c, photo, "image/jpeg", "", {{"Idempotency-Key", std::string(300, 'k')}});
  expect_problem(bad_key, 400, "invalid-parameter");
  expect_problem(c.Get("/v1/captures?limit=0"), 400, "invalid-parameter");
  expect_problem(c.Get("/v1/captures?cursor=nonsense"), 400, "invalid-parameter");
  expect_problem(c.Get((proto::render_path(kept_id_) + "?light=1,2").c_str()), 400,
                 "invalid-parameter");
  expect_problem(c.Get((proto::render_path(kept_id_) + "?light=0,0,-1").c_str()), 400,
                 "invalid-parameter");
  expect_problem(c.Get((proto::render_path(kept_id_) + "?color=red").c_str()), 400,
                 "invalid-parameter");
  // Nothing was stored for any of them.
  EXPECT_EQ(body_json(c.Get("/v1/captures"))["items"].size(), 1u);
}

TEST_F(BadInput, InvalidUtf8AndOverlongValuesAreQuotedNotEchoed) {
  auto c = server_->client();
  std::string photo = jpeg_photo(7);
  std::string overlong(5000, 'x');
  std::vector<std::string> queries = {"?linear=%FF", "?%FF%FE=1", "?resolution=%FF",
                                      "?linear=" + overlong, "?" + overlong + "=1"};
  for (const std::string& query : queries) {
    auto r = upload(c, photo, "image/jpeg", query);
    expect_problem(r, 400, "invalid-parameter");
    std::string detail = body_json(r).value("detail", "");
    EXPECT_LT(detail.size(), 300u) << query.substr(0, 40);
    EXPECT_EQ(detail.find('\xff'), std::string::npos);
  }
  // The same through a form field.
  httplib::MultipartFormDataItems form = {{"photo", photo, "p.jpg", "image/jpeg"},
                                          {"linear", "\xff\xfe", "", ""}};
  expect_problem(c.Post(proto::captures_path().c_str(), form), 400, "invalid-parameter");
  EXPECT_EQ(body_json(c.Get("/v1/captures"))["items"].size(), 1u);
}

TEST_F(BadInput, CursorBeyondInt64IsAProblemNotACrash) {
  auto c = server_->client();
  for (const char* cursor : {"s9999999999999999999", "s9223372036854775808", "s-1", "s"}) {
    auto r = c.Get((std::string("/v1/captures?cursor=") + cursor).c_str());
    expect_problem(r, 400, "invalid-parameter");
    EXPECT_EQ(body_json(r).value("parameter", ""), "cursor") << cursor;
  }
  // The largest one that parses is just past every capture.
  auto last = c.Get("/v1/captures?cursor=s9223372036854775807");
  ASSERT_EQ(last->status, 200) << last->body;
  EXPECT_EQ(body_json(last)["items"].size(), 1u);
}

TEST_F(BadInput, UnknownAndPathLikeIds) {
  auto c = server_->client();
  expect_problem(c.Get("/v1/captures/cap_aaaaaaaaaaaaaaaaaaaaaaaaaa"), 404, "not-found");
  expect_problem(c.Get("/v1/captures/nope"), 404, "not-found");
  expect_problem(c.Delete("/v1/captures/nope"), 404, "not-found");
  expect_problem(c.Get("/v1/captures/cap_aaaaaaaaaaaaaaaaaaaaaaaaaa/maps/normal.png"), 404,
                 "not-found");
  for (const char* path : {"/v1/captures/..%2F..%2Fetc%2Fpasswd", "/v1/captures/%2e%2e",
                           "/v1/captures/../../etc/passwd", "/v1/captures/x%00y",
                           "/v1/captures/%2Fetc%2Fpasswd/maps/normal.png"}) {
    RawResponse r = raw_request(server_->port(), std::string("GET ") + path +
                                                     " HTTP/1.1\r\nHost: x\r\n"
                                                     "Connection: close\r\n\r\n");
    EXPECT_EQ(r.status, 404) << path << "\n" << r.text;
    EXPECT_NE(r.text.find("urn:flashmat:problem:not-found"), std::string::npos) << path;
  }
  expect_problem(c.Get(("/v1/captures/" + std::string(5000, 'a')).c_str()), 404, "not-found");
  expect_problem(c.Get("/no/such/route"), 404, "not-found");
  expect_still_serving();
}

TEST_F(BadInput, WrongMethodOnARealRouteIs405WithAllow) {
  auto c = server_->client();
  auto put = c.Put(proto::capture_path(kept_id_).c_str(), "x", "text/plain");
  expect_problem(put, 405, "method-not-allowed");
  EXPECT_EQ(put->get_header_value("Allow"), "GET, HEAD, DELETE, OPTIONS");
  auto post = c.Post("/healthz", "", "text/plain");
  expect_problem(post, 405, "method-not-allowed");
  EXPECT_EQ(post->get_header_value("Allow"), "GET, HEAD, OPTIONS");
  RawResponse raw = raw_request(server_->port(),
                                "DELETE /v1/captures HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(raw.status, 405) << raw.text;
  EXPECT_NE(raw.text.find("Allow: POST, GET, HEAD, OPTIONS"), std::string::npos) << raw.text;
  // No route at all stays 404, without Allow.
  auto none = c.Put("/no/such/route", "x", "text/plain");
  expect_problem(none, 404, "not-found");
  EXPECT_FALSE(none->has_header("Allow"));
}

TEST_F(BadInput, RepeatedQueryParametersAreRefusedOnEveryRoute) {
  auto c = server_->client();
  // One rule for uploads and reads: a parameter given twice is ambiguous, not "the first".
  expect_problem(c.Get(("/v1/captures/" + kept_id_ + "/render.png?light=1,0,1&light=0,0,2").c_str()),
                 400, "invalid-parameter");
  expect_problem(c.Get("/v1/captures?limit=5&limit=6"), 400, "invalid-parameter");
  expect_problem(upload(c, jpeg_photo(77), "image/jpeg", "?resolution=256&resolution=512"), 400,
                 "invalid-parameter");
}

TEST_F(BadInput, OutputsOfAnUnfinishedCaptureAreNotReady) {
  ServerSetup slow;
  slow.engine = "fake-slow";
  slow.delay_ms = 2000;
  InProcessServer server(slow);
  auto c = server.client();
  std::string id = body_json(upload(c, jpeg_photo(7)))["id"];
  auto r = c.Get(proto::map_path(id, "normal").c_str());
  ASSERT_EQ(r->status, 409);
  EXPECT_EQ(problem_slug(r), "capture-not-ready");
  EXPECT_FALSE(r->get_header_value("Retry-After").empty());
}

TEST(FailedCapture, ReportsAProblemWithoutInternals) {
  ServerSetup setup;
  setup.engine = "fake-fail";
  InProcessServer server(setup);
  auto c = server.client();
  std::string id = body_json(upload(c, jpeg_photo(8)))["id"];
  json failed = wait_capture(c, id);
  ASSERT_EQ(failed["state"], "failed");
  EXPECT_EQ(failed["error"]["type"], proto::problem_type("processing-failed"));
  EXPECT_EQ(failed["error"]["status"], 500);
  EXPECT_EQ(failed.dump().find("secret"), std::string::npos);  // internal text never sent
  auto maps = c.Get(proto::map_path(id, "normal").c_str());
  EXPECT_EQ(maps->status, 409);
  EXPECT_EQ(problem_slug(maps), "capture-failed");
  EXPECT_EQ(maps->body.find("secret"), std::string::npos);
  bool logged = false;
  for (const auto& e : server.log())
    logged = logged || e.dump().find("/secret/path") != std::string::npos;
  EXPECT_TRUE(logged);  // ...but logged
  // A failed capture does not block a retry of the same photo.
  auto retry = upload(c, jpeg_photo(8));
  EXPECT_EQ(retry->status, 202);
  EXPECT_NE(body_json(retry)["id"], id);
}

TEST(Storage, AFullDatabaseGives507AndNotReadyAndDeletesFreeSpace) {
  TempDir dir;
  ServerSetup setup;
  // --db-max-mb: the same SQLITE_FULL as a full disk. A capture's outputs take ~3 MB (the
  // float SVBRDF kept for re-rendering is 2.6 MB), so 12 MB hold a few.
  setup.config.db_max_bytes = 12 << 20;
  setup.config.workers = 1;
  InProcessServer server(setup, dir / "full.db");
  auto c = server.client();
  std::vector<std::string> ids;
  std::optional<httplib::Response> refused;
  for (int seed = 100; seed < 160; ++seed) {
    auto r = upload(c, jpeg_photo(seed, 2048, 1536));
    ASSERT_TRUE(r);
    if (r->status == 507) {
      refused = *r;
      break;
    }
    ASSERT_EQ(r->status, 202) << r->body;
    ids.push_back(body_json(r)["id"]);
  }
  ASSERT_TRUE(refused) << "12 MB never filled";
  ASSERT_GE(ids.size(), 3u);
  EXPECT_EQ(refused->get_header_value("Content-Type"), "application/problem+json");
  EXPECT_EQ(json::parse(refused->body)["type"], proto::problem_type("insufficient-storage"));
  EXPECT_FALSE(refused->get_header_value("Retry-After").empty());
  auto ready = c.Get("/readyz");
  EXPECT_EQ(ready->status, 503);
  EXPECT_FALSE(body_json(ready)["readiness"]["db_writable"].get<bool>());
  // Deleting frees pages: the captures kept finish (their workers were waiting to store
  // outputs), and a new upload fits.
  for (size_t i = 2; i < ids.size(); ++i)
    EXPECT_EQ(c.Delete(proto::capture_path(ids[i]).c_str())->status, 204) << ids[i];
  for (size_t i = 0; i < 2; ++i) EXPECT_EQ(wait_capture(c, ids[i])["state"], "done") << ids[i];
  auto again = upload(c, jpeg_photo(200, 2048, 1536));
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 202) << again->body;
  EXPECT_EQ(wait_capture(c, body_json(again)["id"])["state"], "done");
}

}  // namespace
}  // namespace flashmat::test
