// The real flashmat-server binary as a child process: kill -9 mid-capture and restart, SIGTERM
// drains, and the real (untrained) network end to end when this build has it.
#include "store/store.h"
#include "test_support.h"

namespace flashmat::test {
namespace {

std::string state_in_db(const std::string& db, const std::string& id) {
  auto store_owner = server::open_store({db});
  server::Store& store = *store_owner;
  auto r = store.find_any_tenant(id);
  return r ? proto::state_name(r->state) : "missing";
}

bool is_running(httplib::Client& c, const std::string& id) {
  auto r = c.Get(proto::capture_path(id).c_str());
  return r && r->status == 200 && body_json(r)["state"] == "running";
}

TEST(ServerProcess, KillNineDuringInferenceThenRestartCompletesEverything) {
  TempDir dir;
  std::string db = dir / "crash.db";
  std::string running_id, queued_id;
  {
    ServerProcess s(
        dir, db, {"--engine", "fake-slow", "--fake-delay-ms", "60000", "--workers", "1"}, "first");
    auto c = s.client();
    auto r = upload(c, jpeg_photo(1));
    ASSERT_EQ(r->status, 202) << r->body;
    running_id = body_json(r)["id"];
    r = upload(c, jpeg_photo(2));
    ASSERT_EQ(r->status, 202);
    queued_id = body_json(r)["id"];
    ASSERT_TRUE(wait_for([&] { return is_running(c, running_id); }));
    s.process().signal(SIGKILL);
    EXPECT_EQ(s.process().wait(std::chrono::seconds(10)), 128 + SIGKILL);
  }
  EXPECT_EQ(state_in_db(db, running_id), "running");  // as the dead process left it
  EXPECT_EQ(state_in_db(db, queued_id), "queued");

  ServerProcess s(dir, db, {"--engine", "fake", "--workers", "1"}, "second");
  auto c = s.client();
  json first = wait_capture(c, running_id);
  ASSERT_EQ(first["state"], "done") << first.dump();
  EXPECT_EQ(first["attempts"], 2);  // started once before the crash, once after
  EXPECT_EQ(wait_capture(c, queued_id)["state"], "done");
  EXPECT_EQ(c.Get(proto::map_path(running_id, "normal").c_str())->status, 200);
  EXPECT_NE(s.stderr_text().find("\"requeued_running\":1"), std::string::npos);
}

TEST(ServerProcess, SigtermFinishesRunningCapturesAndExitsCleanly) {
  TempDir dir;
  std::string db = dir / "drain.db";
  std::string a, b;
  {
    ServerProcess s(dir, db, {"--engine", "fake-slow", "--fake-delay-ms", "1500", "--workers", "1"},
                    "first");
    auto c = s.client();
    a = body_json(upload(c, jpeg_photo(3)))["id"];
    b = body_json(upload(c, jpeg_photo(4)))["id"];
    ASSERT_TRUE(wait_for([&] { return is_running(c, a); }));
    s.process().signal(SIGTERM);
    EXPECT_EQ(s.process().wait(std::chrono::seconds(30)), 0) << s.stderr_text();
    EXPECT_NE(s.stderr_text().find("\"event\":\"drained\""), std::string::npos);
    // After the drain nothing listens.
    EXPECT_FALSE(c.Get("/healthz"));
  }
  EXPECT_EQ(state_in_db(db, a), "done");  // it was running: the drain let it finish
  std::string later = state_in_db(db, b);
  EXPECT_TRUE(later == "queued" || later == "done") << later;  // never lost, never stuck

  ServerProcess s(dir, db, {"--engine", "fake", "--workers", "1"}, "second");
  auto c = s.client();
  EXPECT_EQ(wait_capture(c, b)["state"], "done");
}

TEST(ServerProcess, DrainTimeoutRequeuesWhatIsStillRunning) {
  TempDir dir;
  std::string db = dir / "timeout.db";
  std::string id;
  {
    ServerProcess s(dir, db,
                    {"--engine", "fake-slow", "--fake-delay-ms", "60000", "--workers", "1",
                     "--drain-timeout", "200"},
                    "first");
    auto c = s.client();
    id = body_json(upload(c, jpeg_photo(5)))["id"];
    ASSERT_TRUE(wait_for([&] { return is_running(c, id); }));
    s.process().signal(SIGTERM);
    EXPECT_EQ(s.process().wait(std::chrono::seconds(20)), 0) << s.stderr_text();
    // The drain event counts what the next start will find, the requeued capture included.
    const std::string err = s.stderr_text();
    const size_t at = err.find("\"event\":\"drained\"");
    ASSERT_NE(at, std::string::npos) << err;
    const std::string line =
        err.substr(err.rfind('\n', at) + 1, err.find('\n', at) - err.rfind('\n', at) - 1);
    EXPECT_EQ(json::parse(line).value("queued", -1), 1) << line;
  }
  EXPECT_EQ(state_in_db(db, id), "queued");
  ServerProcess s(dir, db, {"--engine", "fake", "--workers", "1"}, "second");
  auto c = s.client();
  EXPECT_EQ(wait_capture(c, id)["state"], "done");
}

TEST(ServerProcess, RefusesBadFlagsAndInsecureBinds) {
  TempDir dir;
  // Usage errors exit 2, naming the flag; the server never starts.
  auto r = run_process({binary("server/flashmat-server"), "--port", "banana"}, dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--port expects a number in [0, 65535], got 'banana'"), std::string::npos)
      << r.err;
  r = run_process({binary("server/flashmat-server"), "--symmetries", "3"}, dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--symmetries must be 1, 2, 4 or 8"), std::string::npos) << r.err;
  r = run_process({binary("server/flashmat-server"), "--colour", "blue"}, dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("unknown option '--colour'"), std::string::npos) << r.err;
  r = run_process({binary("server/flashmat-server"), "--workers"}, dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--workers needs a value"), std::string::npos) << r.err;
  r = run_process({binary("server/flashmat-server"), "--no-bf16=maybe"}, dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--no-bf16 must be true or false"), std::string::npos) << r.err;
  r = run_process({binary("server/flashmat-server"), "keys", "--help"}, dir);
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("keys create NAME"), std::string::npos) << r.out;
  r = run_process({binary("server/flashmat-server"), "keys", "list", "--tenant"}, dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--tenant needs a value"), std::string::npos) << r.err;
  r = run_process({binary("server/flashmat-server"), "--host", "0.0.0.0", "--port", "0", "--engine",
                   "fake", "--db", dir / "x.db"},
                  dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("refusing to listen"), std::string::npos) << r.err;
}

TEST(ServerProcess, KeysCommandPrintsATokenThatAuthenticates) {
  TempDir dir;
  std::string db = dir / "keys.db";
  auto created = run_process(
      {binary("server/flashmat-server"), "keys", "create", "ci", "--tenant", "team", "--db", db},
      dir);
  ASSERT_EQ(created.code, 0) << created.err;
  std::string token = created.out.substr(0, created.out.find('\n'));
  ASSERT_EQ(token.rfind("fmk_", 0), 0u);
  auto listed = run_process({binary("server/flashmat-server"), "keys", "list", "--db", db}, dir);
  EXPECT_NE(listed.out.find("ci\ttenant=team"), std::string::npos);
  EXPECT_EQ(listed.out.find(token), std::string::npos);

  ServerProcess s(dir, db, {"--engine", "fake"});
  auto c = s.client();
  EXPECT_EQ(c.Get("/v1/captures")->status, 401);
  c.set_bearer_token_auth(token);
  EXPECT_EQ(c.Get("/v1/captures")->status, 200);
}

// The real server with the untrained network (one pass), or null when this build has no
// torch engine.
std::unique_ptr<ServerProcess> untrained_torch_server(const TempDir& dir, const std::string& db) {
  try {
    return std::make_unique<ServerProcess>(
        dir, db,
        std::vector<std::string>{"--engine", "torch", "--allow-untrained", "--model",
                                 dir / "missing.safetensors", "--workers", "1", "--threads", "2",
                                 "--symmetries", "1"});
  } catch (const std::runtime_error& e) {
    if (std::string(e.what()).find("no torch engine") != std::string::npos) return nullptr;
    throw;
  }
}

TEST(ServerProcess, UntrainedNetworkEndToEnd) {
  TempDir dir;
  std::string db = dir / "torch.db";
  auto s = untrained_torch_server(dir, db);
  if (!s) GTEST_SKIP() << "this build has no torch engine";
  auto c = s->client();
  auto ready = body_json(c.Get("/readyz"));
  EXPECT_EQ(ready["model_loaded"], true);
  EXPECT_EQ(ready["model_trained"], false);  // said plainly, not hidden
  auto r = upload(c, jpeg_photo(6));
  ASSERT_EQ(r->status, 202) << r->body;
  json done = wait_capture(c, body_json(r)["id"], std::chrono::seconds(180));
  ASSERT_EQ(done["state"], "done") << done.dump();
  EXPECT_EQ(done["model_trained"], false);
  EXPECT_GT(done["timings_ms"]["inference"].get<double>(), 0.0);
  for (const auto& m : proto::map_names()) {
    auto png = c.Get(proto::map_path(done["id"], m).c_str());
    ASSERT_EQ(png->status, 200);
    cv::Mat img = decode(png->body);
    EXPECT_EQ(img.cols, 256) << m;
    EXPECT_EQ(img.channels(), m == "roughness" ? 1 : 3) << m;
  }
  auto render = c.Get((proto::render_path(done["id"]) + "?light=-2,0,1").c_str());
  ASSERT_EQ(render->status, 200) << render->body;
  EXPECT_EQ(decode(render->body).cols, 256);
  // A capture may ask for its own number of passes (this server runs 1); a bad count is a 400
  // naming the parameter, refused before anything is stored.
  auto four = upload(c, jpeg_photo(7), "image/jpeg", "?symmetries=4");
  ASSERT_EQ(four->status, 202) << four->body;
  json four_done = wait_capture(c, body_json(four)["id"], std::chrono::seconds(180));
  ASSERT_EQ(four_done["state"], "done") << four_done.dump();
  EXPECT_EQ(four_done["params"]["symmetries"], 4);
  EXPECT_FALSE(done["params"].contains("symmetries"));
  auto refused = upload(c, jpeg_photo(8), "image/jpeg", "?symmetries=3");
  EXPECT_EQ(refused->status, 400);
  EXPECT_EQ(refused->get_header_value("Content-Type"), "application/problem+json");
  EXPECT_EQ(body_json(refused)["parameter"], "symmetries") << refused->body;
  // Refinement is asked for per capture, with its render budget, and reported in the
  // resource; a budget too small to search is a 400 naming the parameter.
  auto refined = upload(c, jpeg_photo(7), "image/jpeg", "?refine=5");
  ASSERT_EQ(refined->status, 202) << refined->body;
  json refined_done = wait_capture(c, body_json(refined)["id"], std::chrono::seconds(180));
  ASSERT_EQ(refined_done["state"], "done") << refined_done.dump();
  EXPECT_EQ(refined_done["params"]["refine"], 5);
  ASSERT_TRUE(refined_done.contains("refinement")) << refined_done.dump();
  EXPECT_EQ(refined_done["refinement"]["budget"], 5);
  EXPECT_LE(refined_done["refinement"]["renders"].get<int>(), 5);
  EXPECT_EQ(refined_done["refinement"]["exposure"].size(), 3u);
  EXPECT_TRUE(refined_done["timings_ms"].contains("refine"));
  EXPECT_FALSE(done.contains("refinement"));
  auto too_small = upload(c, jpeg_photo(8), "image/jpeg", "?refine=1");
  EXPECT_EQ(too_small->status, 400);
  EXPECT_EQ(body_json(too_small)["parameter"], "refine") << too_small->body;
  // The stored maps re-render to the stored flash preview, and another light changes it.
  auto flash = c.Get(proto::preview_path(done["id"], "flash").c_str());
  auto again = c.Get(proto::render_path(done["id"]).c_str());
  ASSERT_EQ(flash->status, 200);
  ASSERT_EQ(again->status, 200) << again->body;
  cv::Mat a = decode(again->body), f = decode(flash->body);
  ASSERT_EQ(a.size(), f.size());
  EXPECT_EQ(cv::norm(a, f, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(decode(render->body), f, cv::NORM_INF), 0.0);
}

TEST(ServerProcess, LargeCapturesRunOneAtATimeAndSmallOnesPassThem) {
  TempDir dir;
  ServerProcess s(dir, dir / "large.db",
                  {"--engine", "fake-slow", "--fake-delay-ms", "1500", "--workers", "3",
                   "--max-large-captures", "1"});
  auto c = s.client();
  std::vector<std::string> large;
  for (int i = 0; i < 2; ++i) {
    auto r = upload(c, jpeg_photo(30 + i, 1300, 1100), "image/jpeg",
                    "?resolution=1024&fov_degrees=50");
    ASSERT_EQ(r->status, 202) << r->body;
    large.push_back(body_json(r)["id"]);
  }
  auto small = upload(c, jpeg_photo(22));
  ASSERT_EQ(small->status, 202);
  const std::string small_id = body_json(small)["id"];
  for (const auto& id : large) EXPECT_EQ(wait_capture(c, id)["state"], "done");
  EXPECT_EQ(wait_capture(c, small_id)["state"], "done");
  // One of the two large captures waited for the other's slot; the small one never waits.
  const std::string log = s.stderr_text();
  size_t waits = 0;
  for (size_t at = log.find("large_capture_waiting"); at != std::string::npos;
       at = log.find("large_capture_waiting", at + 1))
    ++waits;
  EXPECT_EQ(waits, 1u) << log;
  EXPECT_EQ(log.find("\"capture\":\"" + small_id + "\",\"event\":\"large_capture_waiting"),
            std::string::npos);
}

TEST(ServerProcess, HighResolutionCaptureWithTheRealNetwork) {
  TempDir dir;
  auto s = untrained_torch_server(dir, dir / "hires.db");
  if (!s) GTEST_SKIP() << "this build has no torch engine";
  auto c = s->client();
  // The crop must hold the maps' pixels: a 640x480 photo's crop is under 1024.
  auto small = upload(c, jpeg_photo(23), "image/jpeg", "?resolution=1024");
  EXPECT_EQ(small->status, 422) << small->body;
  EXPECT_EQ(body_json(small)["type"].get<std::string>().find("image-too-small") !=
                std::string::npos,
            true)
      << small->body;

  auto r = upload(c, jpeg_photo(24, 1300, 1100), "image/jpeg", "?resolution=1024&fov_degrees=50");
  ASSERT_EQ(r->status, 202) << r->body;
  json done = wait_capture(c, body_json(r)["id"], std::chrono::seconds(180));
  ASSERT_EQ(done["state"], "done") << done.dump();
  EXPECT_GT(done["timings_ms"]["upsample"].get<double>(), 0.0);  // the network ran at 256
  for (const auto& m : proto::map_names()) {
    auto png = c.Get(proto::map_path(done["id"], m).c_str());
    ASSERT_EQ(png->status, 200);
    EXPECT_EQ(decode(png->body).cols, 1024) << m;
  }
  EXPECT_EQ(decode(c.Get(proto::preview_path(done["id"], "flash").c_str())->body).cols, 1024);
  EXPECT_EQ(decode(c.Get(proto::preview_path(done["id"], "tiled").c_str())->body).cols, 2048);
  auto render = c.Get((proto::render_path(done["id"]) + "?light=-2,0,1").c_str());
  ASSERT_EQ(render->status, 200) << render->body;
  EXPECT_EQ(decode(render->body).cols, 1024);
}

}  // namespace
}  // namespace flashmat::test
