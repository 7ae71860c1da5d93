// What only the SQLite store has (its migration from version 1, its connection pool), plus the
// small codecs the service stores. The store contract itself: store_suite_test.cpp.
#include <sqlite3.h>

#include "crypto.h"
#include "engine/map_planes.h"
#include "http/zip_writer.h"
#include "metrics.h"
#include "store/sqlite_store.h"
#include "test_support.h"

namespace flashmat::test {
namespace {

// A file written by schema version 1 (before the job queue's leases) opens, migrates, and its
// running capture is recovered and claimed under a lease.
TEST(SqliteStore, MigratesAVersionOneFileForward) {
  TempDir dir;
  std::string path = dir / "v1.db";
  {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
    // The released version 1 schema, abridged to what the migration touches and reads.
    std::string v1 = R"sql(
      CREATE TABLE captures (seq INTEGER PRIMARY KEY AUTOINCREMENT, id TEXT NOT NULL UNIQUE,
        tenant TEXT NOT NULL, state TEXT NOT NULL, params TEXT NOT NULL,
        photo_info TEXT NOT NULL, content_sha256 TEXT NOT NULL,
        timings TEXT NOT NULL DEFAULT '{}', error_slug TEXT, error_detail TEXT, model TEXT,
        model_trained INTEGER, attempts INTEGER NOT NULL DEFAULT 0,
        created_ms INTEGER NOT NULL, updated_ms INTEGER NOT NULL, started_ms INTEGER,
        finished_ms INTEGER);
      CREATE TABLE photos (capture_seq INTEGER PRIMARY KEY, bytes BLOB NOT NULL);
      CREATE TABLE outputs (capture_seq INTEGER NOT NULL, name TEXT NOT NULL,
        content_type TEXT NOT NULL, etag TEXT NOT NULL, bytes BLOB NOT NULL,
        PRIMARY KEY (capture_seq, name));
      CREATE TABLE idempotency_keys (tenant TEXT NOT NULL, key TEXT NOT NULL,
        content_sha256 TEXT NOT NULL, capture_seq INTEGER NOT NULL,
        created_ms INTEGER NOT NULL, PRIMARY KEY (tenant, key));
      CREATE TABLE api_keys (name TEXT PRIMARY KEY, tenant TEXT NOT NULL,
        token_sha256 TEXT NOT NULL UNIQUE, created_ms INTEGER NOT NULL, revoked_ms INTEGER);
      PRAGMA user_version = 1;
    )sql";
    v1 += "INSERT INTO captures (id, tenant, state, params, photo_info, content_sha256, "
          "attempts, created_ms, updated_ms) VALUES ('cap_old', 't', 'running', '" +
          json(proto::CaptureParams{}).dump() + "', '" + json(proto::PhotoSummary{}).dump() +
          "', 'x', 1, 1, 1);";
    ASSERT_EQ(sqlite3_exec(db, v1.c_str(), nullptr, nullptr, nullptr), SQLITE_OK);
    sqlite3_close(db);
  }
  server::SqliteStore store(path);
  auto report = store.recover(3);
  EXPECT_EQ(report.requeued_running, 1);
  auto claimed = store.claim("w", 60000, 3);
  ASSERT_TRUE(claimed);
  EXPECT_EQ(claimed->id, "cap_old");
  EXPECT_EQ(claimed->attempts, 2);
  EXPECT_TRUE(store.renew("cap_old", "w", 60000));
  // The columns later migrations added are there: the refinement report (version 3).
  EXPECT_FALSE(store.find("t", "cap_old")->refinement);
  proto::RefinementReport refinement;
  refinement.budget = 3;
  ASSERT_TRUE(store.complete("cap_old", "w", {}, {}, "m", true, refinement));
  EXPECT_EQ(store.find("t", "cap_old")->refinement, refinement);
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
