// The SQLite store's schema and its migrations (PRAGMA user_version = migrations applied).
#include <stdexcept>

#include "store/sqlite_store.h"

namespace flashmat::server {
namespace {

// Migration i takes the schema from user_version i to i + 1. Never edit a released entry;
// append a new one.
const std::vector<std::string>& migrations() {
  static const std::vector<std::string> m = {
      R"sql(
      CREATE TABLE captures (
        seq INTEGER PRIMARY KEY AUTOINCREMENT,
        id TEXT NOT NULL UNIQUE,
        tenant TEXT NOT NULL,
        state TEXT NOT NULL CHECK (state IN ('queued', 'running', 'done', 'failed')),
        params TEXT NOT NULL,
        photo_info TEXT NOT NULL,
        content_sha256 TEXT NOT NULL,
        timings TEXT NOT NULL DEFAULT '{}',
        error_slug TEXT,
        error_detail TEXT,
        model TEXT,
        model_trained INTEGER,
        attempts INTEGER NOT NULL DEFAULT 0,
        created_ms INTEGER NOT NULL,
        updated_ms INTEGER NOT NULL,
        started_ms INTEGER,
        finished_ms INTEGER
      );
      CREATE INDEX captures_by_tenant ON captures (tenant, seq);
      CREATE INDEX captures_by_state ON captures (state, seq);
      -- Identical uploads share a capture unless it failed (a retry should then run again).
      CREATE UNIQUE INDEX captures_dedup ON captures (tenant, content_sha256)
        WHERE state != 'failed';
      CREATE TABLE photos (
        capture_seq INTEGER PRIMARY KEY REFERENCES captures (seq) ON DELETE CASCADE,
        bytes BLOB NOT NULL
      );
      CREATE TABLE outputs (
        capture_seq INTEGER NOT NULL REFERENCES captures (seq) ON DELETE CASCADE,
        name TEXT NOT NULL,
        content_type TEXT NOT NULL,
        etag TEXT NOT NULL,
        bytes BLOB NOT NULL,
        PRIMARY KEY (capture_seq, name)
      );
      CREATE TABLE idempotency_keys (
        tenant TEXT NOT NULL,
        key TEXT NOT NULL,
        content_sha256 TEXT NOT NULL,
        capture_seq INTEGER NOT NULL REFERENCES captures (seq) ON DELETE CASCADE,
        created_ms INTEGER NOT NULL,
        PRIMARY KEY (tenant, key)
      );
      CREATE INDEX idempotency_by_capture ON idempotency_keys (capture_seq);
      CREATE TABLE api_keys (
        name TEXT PRIMARY KEY,
        tenant TEXT NOT NULL,
        token_sha256 TEXT NOT NULL UNIQUE,
        created_ms INTEGER NOT NULL,
        revoked_ms INTEGER
      );
      )sql",
      // 2: the job queue's leases (store.h); a lapsed lease's capture is claimed again.
      R"sql(
      ALTER TABLE captures ADD COLUMN lease_owner TEXT;
      ALTER TABLE captures ADD COLUMN lease_expires_ms INTEGER;
      )sql",
      // 3: what the capture-time refinement did (proto RefinementReport as JSON), when asked.
      R"sql(
      ALTER TABLE captures ADD COLUMN refinement TEXT;
      )sql",
  };
  return m;
}

}  // namespace

void SqliteStore::migrate() {
  auto c = pool_.acquire();
  Transaction tx(*c);
  int64_t version = c->user_version();
  const auto& steps = migrations();
  if (steps.size() != static_cast<size_t>(kSchemaVersion))
    throw std::logic_error("kSchemaVersion does not match the migrations");
  if (version > static_cast<int64_t>(steps.size()))
    throw DbError("database " + describe() + " has schema version " + std::to_string(version) +
                  ", newer than this build understands (" + std::to_string(steps.size()) + ")");
  for (auto v = version; v < static_cast<int64_t>(steps.size()); ++v) {
    c->exec(steps[v]);
    c->exec("PRAGMA user_version = " + std::to_string(v + 1));
  }
  tx.commit();
}

}  // namespace flashmat::server
