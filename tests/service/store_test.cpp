// The capture store on a real SQLite file: schema versioning, the state machine, recovery
// after a crash, idempotency and deduplication; plus the small codecs the service stores.
#include <sqlite3.h>

#include "flashmat/server/capture_store.h"
#include "flashmat/server/crypto.h"
#include "flashmat/server/map_planes.h"
#include "flashmat/server/metrics.h"
#include "flashmat/server/zip_writer.h"
#include "test_support.h"

namespace flashmat::test {
namespace {

using server::CaptureStore;
using server::InsertOutcome;

server::NewCapture new_capture(const std::vector<uint8_t>& photo, const std::string& tenant,
                               const std::string& sha,
                               std::optional<std::string> key = std::nullopt) {
  server::NewCapture n;
  n.id = server::new_capture_id();
  n.tenant = tenant;
  n.content_sha256 = sha;
  n.photo_bytes = &photo;
  n.idempotency_key = std::move(key);
  return n;
}

void set_user_version(const std::string& path, int version) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(db, ("PRAGMA user_version = " + std::to_string(version)).c_str(), nullptr,
                         nullptr, nullptr),
            SQLITE_OK);
  sqlite3_close(db);
}

TEST(CaptureStore, MigratesOnceAndRefusesNewerSchemas) {
  TempDir dir;
  std::string path = dir / "s.db";
  { CaptureStore store(path); }
  { CaptureStore again(path); }  // re-opening an up-to-date file changes nothing
  set_user_version(path, CaptureStore::kSchemaVersion + 1);
  EXPECT_THROW(CaptureStore{path}, server::DbError);
}

TEST(CaptureStore, StateMachineAndDeletion) {
  TempDir dir;
  CaptureStore store(dir / "s.db");
  std::vector<uint8_t> photo = {1, 2, 3};
  auto r = store.insert(new_capture(photo, "t", "sha-a"));
  ASSERT_EQ(r.outcome, InsertOutcome::kCreated);
  std::string id = r.capture->id;
  EXPECT_EQ(store.photo(id), photo);
  EXPECT_FALSE(store.complete(id, {}, {}, "m", false));  // not running yet
  EXPECT_TRUE(store.mark_running(id));
  EXPECT_FALSE(store.mark_running(id));  // already running
  EXPECT_TRUE(store.complete(id, {server::make_output("normal.png", "image/png", {9, 9})},
                             {{"total", 1.0}}, "model", true));
  auto done = store.find("t", id);
  ASSERT_TRUE(done);
  EXPECT_EQ(done->state, proto::CaptureState::kDone);
  EXPECT_EQ(done->attempts, 1);
  EXPECT_EQ(done->model_trained, true);
  EXPECT_EQ(store.output(id, "normal.png")->bytes, (std::vector<uint8_t>{9, 9}));
  EXPECT_FALSE(store.find("other-tenant", id));
  EXPECT_FALSE(store.remove("other-tenant", id));
  EXPECT_TRUE(store.remove("t", id));
  EXPECT_FALSE(store.photo(id));
  EXPECT_FALSE(store.output(id, "normal.png"));  // cascaded
}

TEST(CaptureStore, RecoveryRequeuesRunningAndGivesUpOnRepeatCrashers) {
  TempDir dir;
  std::string path = dir / "s.db";
  std::vector<uint8_t> photo = {1};
  std::string a, b, c;
  {
    CaptureStore store(path);
    a = store.insert(new_capture(photo, "t", "a")).capture->id;
    b = store.insert(new_capture(photo, "t", "b")).capture->id;
    c = store.insert(new_capture(photo, "t", "c")).capture->id;
    store.mark_running(a);  // a crash leaves it running
    // b crashed the server three times already.
    for (int i = 0; i < 3; ++i) {
      store.mark_running(b);
      if (i < 2) store.requeue(b);
    }
  }
  CaptureStore store(path);
  auto report = store.recover(3);
  EXPECT_EQ(report.requeued_running, 1);
  EXPECT_EQ(report.failed_crashing, 1);
  EXPECT_EQ(report.queued, (std::vector<std::string>{a, c}));  // oldest first
  auto failed = store.find("t", b);
  EXPECT_EQ(failed->state, proto::CaptureState::kFailed);
  EXPECT_EQ(failed->error_slug, "processing-crashed");
}

TEST(CaptureStore, IdempotencyKeysAndDeduplication) {
  TempDir dir;
  CaptureStore store(dir / "s.db");
  std::vector<uint8_t> photo = {1};
  auto first = store.insert(new_capture(photo, "t", "same", "k1"));
  ASSERT_EQ(first.outcome, InsertOutcome::kCreated);
  auto replay = store.insert(new_capture(photo, "t", "same", "k1"));
  EXPECT_EQ(replay.outcome, InsertOutcome::kReplayed);
  EXPECT_EQ(replay.capture->id, first.capture->id);
  EXPECT_EQ(store.insert(new_capture(photo, "t", "different", "k1")).outcome,
            InsertOutcome::kKeyConflict);
  auto dup = store.insert(new_capture(photo, "t", "same"));
  EXPECT_EQ(dup.outcome, InsertOutcome::kDuplicate);
  EXPECT_EQ(dup.capture->id, first.capture->id);
  // Keys and hashes are per tenant.
  EXPECT_EQ(store.insert(new_capture(photo, "u", "same", "k1")).outcome, InsertOutcome::kCreated);
  // A failed capture does not absorb a retry.
  store.mark_running(first.capture->id);
  store.fail(first.capture->id, "processing-failed", "x", {});
  EXPECT_EQ(store.insert(new_capture(photo, "t", "same")).outcome, InsertOutcome::kCreated);
}

TEST(Pool, CapsOpenConnectionsAndWaitsForOneToComeBack) {
  TempDir dir;
  server::Pool pool(dir / "pool.db", 2, 8, std::chrono::milliseconds(300));
  std::optional<server::Pool::Lease> a(pool.acquire());
  auto b = pool.acquire();
  auto t0 = std::chrono::steady_clock::now();
  EXPECT_THROW(pool.acquire(), server::DbError);  // a third would exceed the cap
  EXPECT_GE(std::chrono::steady_clock::now() - t0, std::chrono::milliseconds(250));
  std::thread releaser([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    a.reset();
  });
  auto c = pool.acquire();  // waits for the one released, within the bound
  releaser.join();
  c->exec("SELECT 1");
}

TEST(ZipWriter, ReproducibleStoredArchive) {
  server::ZipWriter a, b;
  for (auto* z : {&a, &b}) {
    z->add("one.txt", std::string("hello"));
    z->add("dir/two.bin", std::vector<uint8_t>{0, 1, 2, 255});
  }
  auto za = a.finish(), zb = b.finish();
  EXPECT_EQ(za, zb);  // fixed timestamps: same files, same bytes, same ETag
  std::string s(za.begin(), za.end());
  EXPECT_EQ(s.substr(0, 4), std::string("PK\x03\x04", 4));
  EXPECT_NE(s.find("hello"), std::string::npos);
  // The local header's CRC is the CRC of the data.
  uint32_t crc =
      uint8_t(s[14]) | uint8_t(s[15]) << 8 | uint8_t(s[16]) << 16 | uint32_t(uint8_t(s[17])) << 24;
  EXPECT_EQ(crc, crc32_of("hello"));
  EXPECT_EQ(s.substr(s.size() - 22, 4), std::string("PK\x05\x06", 4));
}

TEST(SvbrdfBlob, RoundTripsAndRejectsGarbage) {
  server::MapPlanes maps(3, 2);
  for (size_t i = 0; i < maps.data.size(); ++i) maps.data[i] = float(i % 7) / 6.f;
  auto blob = server::encode_svbrdf_blob(maps);
  auto back = server::decode_svbrdf_blob(blob);
  ASSERT_EQ(back.width, 3);
  ASSERT_EQ(back.height, 2);
  for (size_t i = 0; i < maps.data.size(); ++i) EXPECT_NEAR(back.data[i], maps.data[i], 1e-4);
  blob.pop_back();
  EXPECT_THROW(server::decode_svbrdf_blob(blob), std::runtime_error);
  EXPECT_THROW(server::decode_svbrdf_blob({'n', 'o'}), std::runtime_error);
}

TEST(Metrics, PrometheusTextFormat) {
  server::Metrics m;
  m.observe_request("/v1/captures", "POST", 202, 0.003);
  m.observe_request("/v1/captures", "POST", 202, 20.0);
  m.observe_stage("inference", 0.9);
  std::string text = m.render({{"flashmat_queue_depth", "Queued.", {{"", 3}}}});
  EXPECT_NE(text.find("# TYPE flashmat_http_requests_total counter"), std::string::npos);
  EXPECT_NE(text.find("flashmat_http_requests_total{route=\"/v1/captures\",method=\"POST\","
                      "status=\"202\"} 2"),
            std::string::npos);
  EXPECT_NE(text.find("le=\"0.005\"} 1"), std::string::npos);  // cumulative buckets
  EXPECT_NE(text.find("le=\"10\"} 1"), std::string::npos);
  EXPECT_NE(text.find("le=\"+Inf\"} 2"), std::string::npos);
  EXPECT_NE(text.find("flashmat_capture_stage_duration_seconds_count{stage=\"inference\"} 1"),
            std::string::npos);
  EXPECT_NE(text.find("# TYPE flashmat_queue_depth gauge\nflashmat_queue_depth 3\n"),
            std::string::npos);
}

}  // namespace
}  // namespace flashmat::test
