// The real flashmat CLI binary against a real server: upload and download, status, list,
// delete, readable errors, a resumable batch with a failure summary, retries on 503, and
// bounded load tests (the default mix, new-capture uploads, end-to-end captures).
#include <memory>
#include <set>

#include "crypto.h"
#include "flashmat/client/cli.h"
#include "flashmat/export/relief.h"
#include "test_support.h"

namespace flashmat::test {
namespace {

std::vector<std::string> cli(const InProcessServer& server, std::vector<std::string> args) {
  std::vector<std::string> argv = {binary("client/flashmat")};
  argv.insert(argv.end(), args.begin(), args.end());
  argv.push_back("--url");
  argv.push_back(server.url());
  return argv;
}

TEST(Cli, UploadWaitDownloadStatusListDelete) {
  InProcessServer server;
  TempDir dir;
  write_file(dir / "tile.jpg", jpeg_photo(1));
  auto up =
      run_process(cli(server, {"upload", dir / "tile.jpg", "--wait", "-o", dir / "out"}), dir);
  ASSERT_EQ(up.code, 0) << up.err;
  EXPECT_NE(up.out.find("done"), std::string::npos) << up.out;
  for (const char* f :
       {"normal.png", "diffuse.png", "roughness.png", "specular.png", "height.png", "ao.png",
        "input.png", "capture.json"})
    EXPECT_TRUE(fsys::exists(dir.path() / "out" / "tile" / f)) << f;
  std::string id = json::parse(read_file(dir / "out/tile/capture.json"))["id"];

  auto status = run_process(cli(server, {"status", id}), dir);
  EXPECT_EQ(status.code, 0);
  EXPECT_NE(status.out.find(id + "  done"), std::string::npos) << status.out;
  auto list = run_process(cli(server, {"list"}), dir);
  EXPECT_NE(list.out.find(id), std::string::npos);
  auto download = run_process(cli(server, {"download", id, "-o", dir / "again"}), dir);
  EXPECT_EQ(download.code, 0) << download.err;
  EXPECT_EQ(read_file(dir / "again/normal.png"), read_file(dir / "out/tile/normal.png"));
  auto glb = run_process(cli(server, {"download", id, "-o", dir / "glb", "--format", "glb"}), dir);
  EXPECT_EQ(glb.code, 0) << glb.err;
  EXPECT_EQ(read_file(dir / ("glb/" + id + ".glb")).substr(0, 4), "glTF");
  auto bad = run_process(cli(server, {"download", id, "-o", dir / "x", "--format", "fbx"}), dir);
  EXPECT_EQ(bad.code, 2) << bad.err;
  EXPECT_NE(bad.err.find("--format must be one or more of glb, mtlx, unreal, unity, blender"),
            std::string::npos)
      << bad.err;
  // upload and batch take --format too.
  write_file(dir / "second.jpg", jpeg_photo(5));
  auto with_exports = run_process(
      cli(server, {"upload", dir / "second.jpg", "-o", dir / "up", "--format", "blender"}), dir);
  ASSERT_EQ(with_exports.code, 0) << with_exports.err;
  std::string second = json::parse(read_file(dir / "up/second/capture.json"))["id"];
  EXPECT_EQ(read_file(dir / ("up/second/" + second + "-blender.zip")).substr(0, 2), "PK");
  EXPECT_EQ(run_process(cli(server, {"upload", dir / "second.jpg", "--format", "glb"}), dir).code, 2);
  auto sets = run_process(
      cli(server, {"download", id, "-o", dir / "sets", "--format", "unreal,mtlx"}), dir);
  EXPECT_EQ(sets.code, 0) << sets.err;
  EXPECT_EQ(read_file(dir / ("sets/" + id + "-unreal.zip")).substr(0, 2), "PK");
  EXPECT_EQ(read_file(dir / ("sets/" + id + "-mtlx.zip")).substr(0, 2), "PK");
  // --bits 16: the PNG sets 16-bit (their own file name), glb as always.
  auto deep = run_process(
      cli(server, {"download", id, "-o", dir / "deep", "--format", "blender,glb", "--bits", "16"}),
      dir);
  EXPECT_EQ(deep.code, 0) << deep.err;
  EXPECT_NE(deep.out.find(id + "-blender-16bit.zip"), std::string::npos) << deep.out;
  EXPECT_EQ(read_file(dir / ("deep/" + id + "-blender-16bit.zip")).substr(0, 2), "PK");
  EXPECT_EQ(read_file(dir / ("deep/" + id + ".glb")).substr(0, 4), "glTF");
  auto no_format = run_process(cli(server, {"download", id, "-o", dir / "nf", "--bits", "16"}), dir);
  EXPECT_EQ(no_format.code, 2);
  EXPECT_NE(no_format.err.find("--bits needs --format"), std::string::npos) << no_format.err;
  auto odd = run_process(
      cli(server, {"download", id, "-o", dir / "odd", "--format", "unity", "--bits", "12"}), dir);
  EXPECT_EQ(odd.code, 2);
  EXPECT_NE(odd.err.find("--bits must be 8 or 16"), std::string::npos) << odd.err;
  auto del = run_process(cli(server, {"delete", id}), dir);
  EXPECT_EQ(del.code, 0);
  auto gone = run_process(cli(server, {"status", id}), dir);
  EXPECT_EQ(gone.code, 1);
  EXPECT_NE(gone.err.find("not-found, HTTP 404"), std::string::npos) << gone.err;
}

TEST(Cli, UploadCarriesTheCaptureParameters) {
  InProcessServer server;
  TempDir dir;
  write_file(dir / "tile.jpg", jpeg_photo(2));
  auto up = run_process(cli(server, {"upload", dir / "tile.jpg", "--wait", "-o", dir / "out",
                                     "--symmetries", "8", "--fov", "60"}),
                        dir);
  ASSERT_EQ(up.code, 0) << up.err;
  const json c = json::parse(read_file(dir / "out/tile/capture.json"));
  EXPECT_EQ(c["params"]["symmetries"], 8) << c.dump();
  EXPECT_EQ(c["params"]["fov_degrees"], 60.0) << c.dump();
}

TEST(Cli, ReadableErrorsAndExitCodes) {
  InProcessServer server;
  TempDir dir;
  write_file(dir / "notes.png", "not an image at all");
  auto bad = run_process(cli(server, {"upload", dir / "notes.png"}), dir);
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.err.find("not-an-image, HTTP 415"), std::string::npos) << bad.err;
  auto usage = run_process(cli(server, {"upload", dir / "notes.png", "--fov", "x"}), dir);
  EXPECT_EQ(usage.code, 2);
  auto passes = run_process(cli(server, {"upload", dir / "notes.png", "--symmetries", "3"}), dir);
  EXPECT_EQ(passes.code, 2);
  EXPECT_NE(passes.err.find("parameter 'symmetries' must be 1, 2, 4 or 8"), std::string::npos)
      << passes.err;
  auto unknown = run_process(cli(server, {"frobnicate"}), dir);
  EXPECT_EQ(unknown.code, 2);
  auto down = run_process({binary("client/flashmat"), "list", "--url", "http://127.0.0.1:1"}, dir);
  EXPECT_EQ(down.code, 1);
  EXPECT_NE(down.err.find("flashmat: error:"), std::string::npos) << down.err;
  // What was tried and what to do, not just "Connection".
  EXPECT_NE(down.err.find("cannot connect to http://127.0.0.1:1"), std::string::npos) << down.err;
  EXPECT_NE(down.err.find("--url"), std::string::npos) << down.err;
}

TEST(Cli, HelpPerCommandAndVersion) {
  TempDir dir;
  const std::string flashmat = binary("client/flashmat");
  for (const char* command : {"upload", "status", "download", "list", "delete", "batch", "capture",
                              "loadtest"}) {
    auto help = run_process({flashmat, command, "--help"}, dir);
    EXPECT_EQ(help.code, 0) << command << ": " << help.err;
    EXPECT_NE(help.out.find(std::string("  ") + command), std::string::npos) << help.out;
    EXPECT_TRUE(help.err.empty()) << help.err;
  }
  // Every flag a command takes is in its usage line.
  auto upload = run_process({flashmat, "upload", "-h"}, dir).out;
  for (const char* flag : {"--wait", "-o", "--wait-timeout", "--fov", "--focal-length", "--linear",
                           "--tileable", "--resolution", "--symmetries", "--refine"})
    EXPECT_NE(upload.find(flag), std::string::npos) << flag;
  auto batch = run_process({flashmat, "batch", "--help"}, dir).out;
  for (const char* flag : {"--concurrency", "--wait-timeout", "--fov", "--resolution", "--symmetries",
                           "--refine"})
    EXPECT_NE(batch.find(flag), std::string::npos) << flag;
  auto version = run_process({flashmat, "--version"}, dir);
  EXPECT_EQ(version.code, 0);
  EXPECT_EQ(version.out.rfind("flashmat ", 0), 0u) << version.out;
  // Every binary answers --version with its own name, and --help with a usage that says so.
  for (const char* tool : {"server/flashmat-server", "client/flashmat-capture", "core/flashmat-synth",
                           "core/flashmat-train", "core/flashmat-eval"}) {
    const std::string name = fsys::path(tool).filename().string();
    auto v = run_process({binary(tool), "--version"}, dir);
    EXPECT_EQ(v.code, 0) << tool << v.err;
    EXPECT_EQ(v.out, name + " " + version.out.substr(std::string("flashmat ").size())) << tool;
    auto h = run_process({binary(tool), "--help"}, dir);
    EXPECT_EQ(h.code, 0) << tool << h.err;
    EXPECT_NE(h.out.find("--version"), std::string::npos) << tool << h.out;
  }
  auto unknown_class = run_process({binary("core/flashmat-eval"), "--classes", "silk"}, dir);
  EXPECT_EQ(unknown_class.code, 2);
  EXPECT_NE(unknown_class.err.find("unknown material class 'silk'"), std::string::npos)
      << unknown_class.err;
  auto capture_help = run_process({binary("client/flashmat-capture"), "-h"}, dir).out;
  for (const char* flag : {"--format", "--model", "--allow-untrained", "--threads", "--fov",
                           "--focal-length", "--linear", "--tileable", "--resolution", "--symmetries",
                           "--refine"})
    EXPECT_NE(capture_help.find(flag), std::string::npos) << flag;
  auto unknown = run_process({flashmat, "frobnicate", "--help"}, dir);
  EXPECT_EQ(unknown.code, 2);
}

TEST(Cli, UploadsAreNamedByFileAndListShowsTheNames) {
  InProcessServer server;
  TempDir dir;
  write_file(dir / "oak board.jpg", jpeg_photo(31));
  auto up = run_process(cli(server, {"upload", dir / "oak board.jpg", "--wait"}), dir);
  ASSERT_EQ(up.code, 0) << up.err;
  auto list = run_process(cli(server, {"list"}), dir);
  ASSERT_EQ(list.code, 0) << list.err;
  EXPECT_NE(list.out.find("oak board.jpg"), std::string::npos) << list.out;
}

TEST(Cli, BatchIsResumableAndSummarisesFailures) {
  InProcessServer server;
  TempDir dir;
  fsys::create_directories(dir.path() / "in");
  for (int i = 0; i < 4; ++i)
    write_file(dir / ("in/p" + std::to_string(i) + ".jpg"), jpeg_photo(10 + i));
  write_file(dir / "in/broken.jpg", jpeg_photo(20).substr(0, 300));
  write_file(dir / "in/readme.txt", "ignored");

  auto first = run_process(
      cli(server, {"batch", dir / "in", "-o", dir / "out", "--concurrency", "3", "--format", "glb"}),
      dir);
  EXPECT_EQ(first.code, 1);  // one photo failed
  EXPECT_NE(first.out.find("5 photos: 4 captured, 0 already done, 1 failed"), std::string::npos)
      << first.out << first.err;
  EXPECT_NE(first.out.find("FAILED broken.jpg"), std::string::npos);
  EXPECT_NE(first.out.find("corrupt-image"), std::string::npos) << first.out;
  json manifest = json::parse(read_file(dir / "out/manifest.json"));
  EXPECT_EQ(manifest["items"]["p0.jpg"]["state"], "done");
  for (int i = 0; i < 4; ++i)
    EXPECT_TRUE(fsys::exists(dir.path() / "out" / ("p" + std::to_string(i)) / "normal.png"));
  const std::string p0 = manifest["items"]["p0.jpg"]["capture"];
  EXPECT_EQ(read_file(dir / ("out/p0/" + p0 + ".glb")).substr(0, 4), "glTF");  // --format

  // Resume: done photos are skipped, an interrupted one (deleted outputs) is fetched again
  // without a new upload.
  fsys::remove_all(dir.path() / "out" / "p2");
  fsys::remove(dir.path() / "in" / "broken.jpg");
  auto second = run_process(cli(server, {"batch", dir / "in", "-o", dir / "out"}), dir);
  EXPECT_EQ(second.code, 0) << second.out << second.err;
  EXPECT_NE(second.out.find("4 photos: 1 captured, 3 already done, 0 failed"), std::string::npos)
      << second.out;
  EXPECT_TRUE(fsys::exists(dir.path() / "out/p2/normal.png"));
  EXPECT_EQ(json::parse(server.client().Get("/v1/captures")->body)["items"].size(), 4u);
}

TEST(Cli, BatchRetriesWhenTheQueueIsFull) {
  ServerSetup setup = slow_single_worker(300, 1);
  setup.config.retry_after_s = 1;
  InProcessServer server(setup);
  TempDir dir;
  fsys::create_directories(dir.path() / "in");
  for (int i = 0; i < 4; ++i)
    write_file(dir / ("in/q" + std::to_string(i) + ".jpg"), jpeg_photo(30 + i));
  auto r = run_process(cli(server, {"batch", dir / "in", "-o", dir / "out", "--concurrency", "4"}),
                       dir, {}, std::chrono::seconds(90));
  EXPECT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("4 photos: 4 captured"), std::string::npos) << r.out;
  bool saw_503 = false;
  for (const auto& e : server.log()) saw_503 = saw_503 || (e.value("status", 0) == 503);
  EXPECT_TRUE(saw_503);  // the queue did fill, and the client waited its turn
}

TEST(Cli, ApiKeyFromEnvironment) {
  TempDir dir;
  std::string db = dir / "k.db";
  std::string token = server::new_api_token();
  server::open_store({db})->create_key("cli", "cli", server::sha256_hex(token));
  InProcessServer server({}, db);
  auto without = run_process(cli(server, {"list"}), dir);
  EXPECT_EQ(without.code, 1);
  EXPECT_NE(without.err.find("unauthorized"), std::string::npos);
  auto with = run_process(cli(server, {"list"}), dir, {"FLASHMAT_API_KEY=" + token});
  EXPECT_EQ(with.code, 0) << with.err;
}

TEST(Cli, ConnectionOptionsBeforeTheCommand) {
  TempDir dir;
  std::string db = dir / "g.db";
  std::string token = server::new_api_token();
  server::open_store({db})->create_key("cli", "cli", server::sha256_hex(token));
  InProcessServer server({}, db);
  write_file(dir / "tile.jpg", jpeg_photo(60));
  std::string flashmat = binary("client/flashmat");
  // As the usage text shows them: before the command.
  auto up = run_process({flashmat, "--url", server.url(), "--api-key", token, "--timeout", "30",
                         "upload", dir / "tile.jpg", "--wait"},
                        dir);
  ASSERT_EQ(up.code, 0) << up.err;
  EXPECT_NE(up.out.find("done"), std::string::npos) << up.out;
  auto list = run_process({flashmat, "--url=" + server.url(), "--api-key=" + token, "list"}, dir);
  EXPECT_EQ(list.code, 0) << list.err;
  EXPECT_NE(list.out.find("done"), std::string::npos) << list.out;
  // Mixed: one before, one after the command.
  auto mixed = run_process({flashmat, "--url", server.url(), "list", "--api-key", token}, dir);
  EXPECT_EQ(mixed.code, 0) << mixed.err;
  auto no_command = run_process({flashmat, "--url", server.url()}, dir);
  EXPECT_EQ(no_command.code, 2);
  auto no_value = run_process({flashmat, "--url"}, dir);
  EXPECT_EQ(no_value.code, 2);
  EXPECT_NE(no_value.err.find("--url needs a value"), std::string::npos) << no_value.err;
}

TEST(Cli, TimeoutBoundsEachRead) {
  // A listener that never answers: the kernel completes the handshake, nobody reads.
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  ASSERT_EQ(listen(fd, 8), 0);
  socklen_t len = sizeof addr;
  getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  std::string url = "http://127.0.0.1:" + std::to_string(ntohs(addr.sin_port));
  TempDir dir;
  std::string flashmat = binary("client/flashmat");
  for (const auto& argv :
       {std::vector<std::string>{flashmat, "--timeout", "1", "--url", url, "list"},
        std::vector<std::string>{flashmat, "list", "--url", url, "--timeout", "1"}}) {
    auto t0 = std::chrono::steady_clock::now();
    auto r = run_process(argv, dir, {}, std::chrono::seconds(20));  // the default is 60 s
    EXPECT_EQ(r.code, 1) << r.err;
    EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(10));
  }
  auto bad = run_process({flashmat, "--timeout", "soon", "list", "--url", url}, dir);
  EXPECT_EQ(bad.code, 2);
  close(fd);
}

TEST(Cli, BatchUploadsAFailedCaptureAgainOnARerun) {
  TempDir dir;
  std::string db = dir / "b.db";
  fsys::create_directories(dir.path() / "in");
  write_file(dir / "in/a.jpg", jpeg_photo(61));
  {
    ServerSetup failing;
    failing.engine = "fake-fail";
    InProcessServer server(failing, db);
    auto r = run_process(cli(server, {"batch", dir / "in", "-o", dir / "out"}), dir);
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.out.find("1 photos: 0 captured, 0 already done, 1 failed"), std::string::npos)
        << r.out << r.err;
  }
  // The cause is gone (here: a working engine on the same database); the rerun tries again.
  InProcessServer server({}, db);
  auto r = run_process(cli(server, {"batch", dir / "in", "-o", dir / "out"}), dir);
  EXPECT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("1 photos: 1 captured, 0 already done, 0 failed"), std::string::npos)
      << r.out;
  EXPECT_TRUE(fsys::exists(dir.path() / "out/a/normal.png"));
  json manifest = json::parse(read_file(dir / "out/manifest.json"));
  EXPECT_EQ(manifest["items"]["a.jpg"]["state"], "done");
  EXPECT_EQ(manifest["items"]["a.jpg"]["attempt"], 2);
  auto items = json::parse(server.client().Get("/v1/captures")->body)["items"];
  ASSERT_EQ(items.size(), 2u);  // the failed capture and the new one
  EXPECT_EQ(items[0]["state"], "done");
  EXPECT_EQ(items[1]["state"], "failed");
}

TEST(Cli, LoadtestIsBoundedAndReportsPercentiles) {
  InProcessServer server;
  TempDir dir;
  write_file(dir / "p.jpg", jpeg_photo(40));
  auto r = run_process(cli(server, {"loadtest", "--concurrency", "2", "--duration", "1",
                                    "--max-requests", "200", "--photo", dir / "p.jpg"}),
                       dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("req/s"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("GET /healthz"), std::string::npos);
  EXPECT_NE(r.out.find("POST /v1/captures"), std::string::npos);
  EXPECT_NE(r.out.find("p99 ms"), std::string::npos);
  int requests = std::stoi(r.out);
  EXPECT_GT(requests, 0);
  EXPECT_LE(requests, 200);
}

// One route's row of a loadtest table (count, errors, latencies, statuses); "" if absent.
std::string loadtest_row(const std::string& out, const std::string& route) {
  size_t at = out.find(route + " ");
  return at == std::string::npos ? "" : out.substr(at, out.find('\n', at) - at);
}

TEST(Cli, LoadtestUniqueUploadsAreNewCaptures) {
  InProcessServer server;
  TempDir dir;
  write_file(dir / "p.jpg", jpeg_photo(41));
  auto r = run_process(
      cli(server, {"loadtest", "--routes", "upload", "--unique", "--photo", dir / "p.jpg",
                   "--concurrency", "4", "--duration", "10", "--max-requests", "12"}),
      dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out.find("GET /healthz"), std::string::npos) << r.out;  // only the routes asked for
  // Every upload was a new capture (202), none a duplicate (200) of another.
  EXPECT_NE(loadtest_row(r.out, "POST /v1/captures").find("202:12"), std::string::npos) << r.out;
  auto list = json::parse(server.client().Get("/v1/captures?limit=100")->body);
  EXPECT_EQ(list["items"].size(), 12u);
}

TEST(Cli, LoadtestCaptureRouteWaitsUntilDone) {
  InProcessServer server;
  TempDir dir;
  write_file(dir / "p.jpg", jpeg_photo(42));
  auto r =
      run_process(cli(server, {"loadtest", "--routes", "capture", "--photo", dir / "p.jpg",
                               "--concurrency", "2", "--duration", "10", "--max-requests", "4"}),
                  dir, {}, std::chrono::seconds(60));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(loadtest_row(r.out, "capture end-to-end").find("200:4"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("captures: 4 done"), std::string::npos) << r.out;
  // Named: a range-for over a member of a temporary would iterate freed memory (TSan saw it).
  const json list = json::parse(server.client().Get("/v1/captures")->body);
  for (const auto& c : list["items"]) EXPECT_EQ(c["state"], "done");
}

TEST(Cli, LoadtestRefusesRoutesItCannotRun) {
  InProcessServer server;
  TempDir dir;
  write_file(dir / "p.png", png_photo(43));
  for (const std::vector<std::string>& args : {std::vector<std::string>{"--routes", "status"},
                                               {"--routes", "upload"},
                                               {"--routes", "health,bogus"},
                                               {"--routes", "capture", "--photo", dir / "p.png"}}) {
    std::vector<std::string> argv = {"loadtest", "--duration", "1"};
    argv.insert(argv.end(), args.begin(), args.end());
    auto r = run_process(cli(server, argv), dir);
    EXPECT_EQ(r.code, 2) << args[1] << ": " << r.err;
  }
}

// One pipeline (issue 13): the same photo captured by a server with the torch engine and by
// `flashmat capture` with the same model gives the same maps, byte for byte, and a
// capture.json from the same writer that agrees on everything but the server's bookkeeping.
TEST(Cli, OfflineAndServerCapturesAgree) {
  TempDir dir;
  const std::string model = std::string(FLASHMAT_SOURCE_DIR) + "/models/default.safetensors";
  std::unique_ptr<ServerProcess> server;
  try {
    server = std::make_unique<ServerProcess>(
        dir, dir / "captures.db",
        std::vector<std::string>{"--engine", "torch", "--model", model, "--workers", "1",
                                 "--threads", "2"});
  } catch (const std::runtime_error& e) {
    if (std::string(e.what()).find("no torch engine") != std::string::npos)
      GTEST_SKIP() << "this build has no torch engine";
    throw;
  }
  write_file(dir / "board.jpg", jpeg_photo(61));
  auto up = run_process({binary("client/flashmat"), "--url", server->url(), "upload",
                         dir / "board.jpg", "-o", dir / "server", "--symmetries", "2"},
                        dir, {}, std::chrono::seconds(180));
  ASSERT_EQ(up.code, 0) << up.err;
  auto off = run_process({binary("client/flashmat"), "capture", dir / "board.jpg", "-o",
                          dir / "offline", "--model", model, "--threads", "2", "--symmetries", "2"},
                         dir, {}, std::chrono::seconds(180));
  ASSERT_EQ(off.code, 0) << off.err;
  for (const char* m : {"normal", "diffuse", "roughness", "specular", "height", "ao"})
    EXPECT_EQ(read_file(dir / ("server/board/" + std::string(m) + ".png")),
              read_file(dir / ("offline/" + std::string(m) + ".png")))
        << m;
  json s = json::parse(read_file(dir / "server/board/capture.json"));
  json o = json::parse(read_file(dir / "offline/capture.json"));
  for (const char* key : {"params", "photo", "model", "model_trained", "content_sha256", "maps",
                          "brdf", "plane", "height_range_plane_units", "state"})
    EXPECT_EQ(s[key], o[key]) << key;
  std::set<std::string> server_keys, offline_keys;
  for (const auto& [k, v] : s.items()) server_keys.insert(k);
  for (const auto& [k, v] : o.items()) offline_keys.insert(k);
  EXPECT_EQ(server_keys, offline_keys);
  EXPECT_EQ(s["params"]["name"], "board.jpg");
  EXPECT_FALSE(s["id"].get<std::string>().empty());
  EXPECT_EQ(o["id"], "");  // no server made it
  // Tileable too: both cut and blend the same planes the same way.
  auto up_tiled = run_process({binary("client/flashmat"), "--url", server->url(), "upload",
                               dir / "board.jpg", "-o", dir / "server-tiled", "--symmetries", "2",
                               "--tileable"},
                              dir, {}, std::chrono::seconds(180));
  ASSERT_EQ(up_tiled.code, 0) << up_tiled.err;
  auto off_tiled = run_process({binary("client/flashmat"), "capture", dir / "board.jpg", "-o",
                                dir / "offline-tiled", "--model", model, "--threads", "2",
                                "--symmetries", "2", "--tileable"},
                               dir, {}, std::chrono::seconds(180));
  ASSERT_EQ(off_tiled.code, 0) << off_tiled.err;
  for (const char* m : {"normal", "diffuse", "roughness", "specular"})
    EXPECT_EQ(read_file(dir / ("server-tiled/board/" + std::string(m) + ".png")),
              read_file(dir / ("offline-tiled/" + std::string(m) + ".png")))
        << m;
  // Refined too: the same maps and the same report in capture.json, but for its timing.
  auto up_refined = run_process({binary("client/flashmat"), "--url", server->url(), "upload",
                                 dir / "board.jpg", "-o", dir / "server-refined", "--symmetries",
                                 "2", "--refine", "28"},
                                dir, {}, std::chrono::seconds(180));
  ASSERT_EQ(up_refined.code, 0) << up_refined.err;
  EXPECT_NE(up_refined.out.find("refined: "), std::string::npos) << up_refined.out;
  auto off_refined = run_process({binary("client/flashmat"), "capture", dir / "board.jpg", "-o",
                                  dir / "offline-refined", "--model", model, "--threads", "2",
                                  "--symmetries", "2", "--refine", "28"},
                                 dir, {}, std::chrono::seconds(180));
  ASSERT_EQ(off_refined.code, 0) << off_refined.err;
  EXPECT_NE(off_refined.out.find("refined: "), std::string::npos) << off_refined.out;
  for (const char* m : {"normal", "diffuse", "roughness", "specular"})
    EXPECT_EQ(read_file(dir / ("server-refined/board/" + std::string(m) + ".png")),
              read_file(dir / ("offline-refined/" + std::string(m) + ".png")))
        << m;
  json sr = json::parse(read_file(dir / "server-refined/board/capture.json"));
  json orf = json::parse(read_file(dir / "offline-refined/capture.json"));
  ASSERT_TRUE(sr.contains("refinement")) << sr.dump(2);
  ASSERT_TRUE(orf.contains("refinement")) << orf.dump(2);
  EXPECT_EQ(sr["refinement"]["budget"], 28);
  EXPECT_EQ(sr["params"]["refine"], 28);
  EXPECT_TRUE(sr["timings_ms"].contains("refine"));
  sr["refinement"].erase("milliseconds");
  orf["refinement"].erase("milliseconds");
  EXPECT_EQ(sr["refinement"], orf["refinement"]);
  EXPECT_NE(sr["content_sha256"], s["content_sha256"]);  // a different capture from the plain one
  EXPECT_FALSE(s.contains("refinement"));
  // The CLI refuses a budget the server would refuse, before any upload.
  auto bad = run_process({binary("client/flashmat"), "--url", server->url(), "upload",
                          dir / "board.jpg", "--refine", "2"},
                         dir, {}, std::chrono::seconds(60));
  EXPECT_EQ(bad.code, 2) << bad.out << bad.err;
  EXPECT_NE(bad.err.find("'refine'"), std::string::npos) << bad.err;
}

TEST(Cli, RefinementTextSaysWhatWasKeptAndWhy) {
  proto::RefinementReport r;
  EXPECT_EQ(flashmat::client::refinement_text(r), "refined: kept the network's maps");
  r.questioned = true;
  r.renders = 28;
  r.finish_roughness = 0.36;
  r.network_score = 0.252;
  r.dielectric_score = 0.317;
  EXPECT_EQ(flashmat::client::refinement_text(r),
            "refined: kept the network's maps (a dielectric finish of roughness 0.36 implies a "
            "less even diffuse: 0.317 against 0.252)");
  r.dielectric = true;
  EXPECT_EQ(flashmat::client::refinement_text(r), "refined: dielectric, roughness 0.36");
}

TEST(Cli, OfflineCaptureWritesTheSameFiles) {
  TempDir dir;
  write_file(dir / "tile.jpg", jpeg_photo(50));
  auto r =
      run_process({binary("client/flashmat"), "capture", dir / "tile.jpg", "-o", dir / "out",
                   "--allow-untrained", "--model", dir / "missing.safetensors", "--threads", "2"},
                  dir, {}, std::chrono::seconds(180));
  if (r.code == 1 && r.err.find("has no network") != std::string::npos)
    GTEST_SKIP() << "this build has no network";
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("(untrained model)"), std::string::npos) << r.out;
  for (const char* f :
       {"normal.png", "diffuse.png", "roughness.png", "specular.png", "height.png", "ao.png",
        "input.png", "capture.json"})
    EXPECT_TRUE(fsys::exists(dir.path() / "out" / f)) << f;
  EXPECT_EQ(decode(read_file(dir / "out/normal.png")).cols, 256);
  EXPECT_EQ(json::parse(read_file(dir / "out/capture.json"))["model_trained"], false);
  auto bad = run_process({binary("client/flashmat"), "capture", dir / "missing.jpg", "-o",
                          dir / "out2", "--allow-untrained", "--model", dir / "none"},
                         dir, {}, std::chrono::seconds(180));
  EXPECT_EQ(bad.code, 1);
  EXPECT_NE(bad.err.find("flashmat: error:"), std::string::npos);
  // A symmetrised capture runs; a bad count is refused with a readable line.
  auto sym = run_process(
      {binary("client/flashmat"), "capture", dir / "tile.jpg", "-o", dir / "out4",
       "--allow-untrained", "--model", dir / "missing.safetensors", "--symmetries", "4"},
      dir, {}, std::chrono::seconds(180));
  ASSERT_EQ(sym.code, 0) << sym.err;
  EXPECT_EQ(decode(read_file(dir / "out4/roughness.png")).cols, 256);
  // Tileable offline as on the server: every map wraps without a seam. Exports beside.
  auto tiled = run_process(
      {binary("client/flashmat"), "capture", dir / "tile.jpg", "-o", dir / "out6",
       "--allow-untrained", "--model", dir / "missing.safetensors", "--tileable", "--format",
       "glb,unity", "--bits", "16"},
      dir, {}, std::chrono::seconds(180));
  ASSERT_EQ(tiled.code, 0) << tiled.err;
  EXPECT_EQ(read_file(dir / "out6/tile.glb").substr(0, 4), "glTF");
  EXPECT_EQ(cv::imread(dir / "out6/unity/tile_MetallicSmoothness.png", cv::IMREAD_UNCHANGED).type(),
            CV_16UC4);
  EXPECT_EQ(cv::imread(dir / "out6/unity/tile_Albedo.png", cv::IMREAD_UNCHANGED).depth(), CV_16U);
  for (const char* m : {"normal", "diffuse", "roughness", "specular"}) {
    cv::Mat texels;
    cv::imread(dir / ("out6/" + std::string(m) + ".png"), cv::IMREAD_UNCHANGED)
        .convertTo(texels, CV_32F, 1.0 / 255);
    EXPECT_LE(seam_ratio(texels), 1.2) << m;
  }
  // Bad parameters are usage errors (exit 2, the line names them), as in every command.
  for (const auto& [flag, value] : std::vector<std::pair<std::string, std::string>>{
           {"--symmetries", "3"}, {"--symmetries", "two"}, {"--threads", "999"}}) {
    auto refused = run_process(
        {binary("client/flashmat"), "capture", dir / "tile.jpg", "-o", dir / "out5",
         "--allow-untrained", "--model", dir / "missing.safetensors", flag, value},
        dir, {}, std::chrono::seconds(180));
    EXPECT_EQ(refused.code, 2) << flag << " " << value;
    EXPECT_NE(refused.err.find(flag.substr(2)), std::string::npos) << refused.err;
    EXPECT_FALSE(fsys::exists(dir.path() / "out5" / "normal.png"));
  }
}

}  // namespace
}  // namespace flashmat::test
