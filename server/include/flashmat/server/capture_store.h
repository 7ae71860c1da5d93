// The capture store: captures, their photos, outputs (map PNGs, previews, the stored SVBRDF),
// idempotency keys and API keys, in one SQLite file. The schema is versioned with
// `PRAGMA user_version` and migrated forward on open; a file from a newer build is refused.
//
// Every write is one IMMEDIATE transaction that has committed (synchronous=FULL) when the call
// returns, so an upload acknowledged with 202 survives kill -9 and power loss.
// Thread safety: safe for concurrent use from any number of threads (a pool of connections;
// SQLite serialises writers, the busy timeout queues them).
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "flashmat/proto/api.h"
#include "flashmat/server/output.h"
#include "flashmat/server/sqlite.h"

namespace flashmat::server {

int64_t now_ms();                     // wall clock, milliseconds since the Unix epoch
using proto::format_time;  // RFC 3339 UTC with milliseconds (proto/api.h)

struct CaptureRecord {
  int64_t seq = 0;  // insertion order: the list's sort key and cursor
  std::string id;
  std::string tenant;
  proto::CaptureState state = proto::CaptureState::kQueued;
  proto::CaptureParams params;
  proto::PhotoSummary photo;
  proto::StageTimings timings;
  std::string content_sha256;
  std::optional<std::string> error_slug;    // problem slug when failed
  std::optional<std::string> error_detail;  // user-safe text when failed
  std::optional<std::string> model;
  std::optional<bool> model_trained;
  int attempts = 0;
  int64_t created_ms = 0, updated_ms = 0;
  std::optional<int64_t> started_ms, finished_ms;
};

struct NewCapture {
  std::string id;
  std::string tenant;
  proto::CaptureParams params;
  proto::PhotoSummary photo;
  std::string content_sha256;  // photo bytes + canonical params
  const std::vector<uint8_t>* photo_bytes = nullptr;
  std::optional<std::string> idempotency_key;
};

enum class InsertOutcome {
  kCreated,      // a new capture, queued
  kReplayed,     // the idempotency key was used before with the same request
  kDuplicate,    // same photo and parameters as a capture this tenant already has
  kKeyConflict,  // the idempotency key was used before with a different request
};

struct InsertResult {
  InsertOutcome outcome = InsertOutcome::kCreated;
  std::optional<CaptureRecord> capture;  // absent for kKeyConflict
};

struct RecoveryReport {
  std::vector<std::string> queued;  // to run, oldest first
  int requeued_running = 0;         // were running when the previous process died
  int failed_crashing = 0;          // crashed the worker max_attempts times: marked failed
};

struct ApiKey {
  std::string name, tenant;
  int64_t created_ms = 0;
  std::optional<int64_t> revoked_ms;
};

class CaptureStore {
 public:
  static constexpr int kSchemaVersion = 1;

  // Opens (creating if needed) and migrates. Throws DbError. At most `max_connections` are open
  // at once; more callers wait for one (see Pool).
  // max_bytes > 0 caps the database file (a quota; writes beyond throw DbFullError, as on a
  // full disk).
  explicit CaptureStore(const std::string& path, size_t max_connections = Pool::kDefaultMaxOpen,
                        int64_t max_bytes = 0);

  // Looks up what an upload would hit: a replay, a duplicate or a key conflict (outcome
  // kCreated means none). Lets the caller skip decoding and queueing for repeats. Writes only
  // on a duplicate with a key: the key is then recorded for the capture it hit, as insert()
  // does, so the same key on another photo is a conflict.
  InsertResult find_existing(const std::string& tenant, const std::optional<std::string>& key,
                             const std::string& content_sha256);
  // The same checks, then the insert, atomically.
  InsertResult insert(const NewCapture& capture);

  std::optional<CaptureRecord> find(const std::string& tenant, const std::string& id);
  std::optional<CaptureRecord> find_any_tenant(const std::string& id);
  // Newest first; `before_seq` = 0 starts at the newest. Returns up to `limit` records.
  std::vector<CaptureRecord> list(const std::string& tenant, int limit, int64_t before_seq);
  bool remove(const std::string& tenant, const std::string& id);  // false when not found

  std::optional<std::vector<uint8_t>> photo(const std::string& id);
  std::optional<Output> output(const std::string& id, const std::string& name);
  std::optional<std::string> output_etag(const std::string& id, const std::string& name);

  // Worker transitions; each returns false when the capture is gone or not in the expected
  // state (deleted while running, say), in which case nothing is written.
  bool mark_running(const std::string& id);  // queued -> running, attempts + 1
  bool complete(const std::string& id, const std::vector<Output>& outputs,
                const proto::StageTimings& timings, const std::string& model, bool trained);
  bool fail(const std::string& id, const std::string& slug, const std::string& detail,
            const proto::StageTimings& timings);
  bool requeue(const std::string& id);  // running -> queued

  // At startup: running -> queued (or failed after max_attempts starts), then every queued id.
  RecoveryReport recover(int max_attempts);

  std::map<proto::CaptureState, int64_t> count_by_state();
  bool writable();  // can take the write lock right now

  // API keys. Only the SHA-256 of a token is stored.
  void create_key(const std::string& name, const std::string& tenant,
                  const std::string& token_sha256);
  bool revoke_key(const std::string& name);
  std::vector<ApiKey> list_keys();
  // Keys are only ever revoked, never deleted: true once any key was created, even if every
  // key has been revoked since (so `--auth auto` never falls back to anonymous).
  bool any_key_created();
  std::optional<std::string> tenant_for_token(const std::string& token_sha256);

  const std::string& path() const { return pool_.path(); }

 private:
  void migrate();
  Pool pool_;
};

}  // namespace flashmat::server
