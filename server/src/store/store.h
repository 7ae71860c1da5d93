// The capture store: captures, their photos, outputs (map PNGs, previews, the stored SVBRDF),
// idempotency keys, API keys and the job queue. Two implementations behind one interface:
// SQLite (one file beside one process, the embedded default) and PostgreSQL (one database
// shared by any number of servers on any number of machines). open_store() picks one from
// `--db`: a `postgresql://` (or `postgres://`) URL, or else a file path.
//
// Contract, both stores:
// - Every write has committed durably when the call returns, so an upload acknowledged with
//   202 survives kill -9 of the server.
// - The job queue lives in the store. A worker claims the oldest queued capture with a lease
//   (claim), renews it while it works (renew), and finishes with complete, fail or requeue,
//   each of which only applies while the caller still holds the lease. A capture whose lease
//   ran out (its worker died) is claimed again by the next claim; one that has started
//   max_attempts times without finishing is marked failed (`processing-crashed`) instead.
// - Schemas are versioned and migrated forward on open, by one process at a time; a database
//   from a newer build is refused (DbError).
// Thread safety: safe for concurrent use from any number of threads and processes (a bounded
// pool of connections; more callers wait for one).
// Errors: DbError for anything the database refuses, DbFullError when it is out of space,
// DbUnavailableError when it cannot be reached (retrying later helps with both).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "flashmat/proto/api.h"
#include "flashmat/server/output.h"

namespace flashmat::server {

// Any store failure. Internal: the HTTP layer logs it and answers 500 without the text.
class DbError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The database or its disk is full: retrying helps once space is freed (HTTP 507).
class DbFullError : public DbError {
 public:
  using DbError::DbError;
};

// The database cannot be reached (down, restarting, network): HTTP 503 with Retry-After.
class DbUnavailableError : public DbError {
 public:
  using DbError::DbError;
};

int64_t now_ms();          // wall clock, milliseconds since the Unix epoch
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
  std::optional<proto::RefinementReport> refinement;  // when the capture asked for it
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
  int64_t queued = 0;        // captures waiting for a worker
  int requeued_running = 0;  // were running when their worker died
  int failed_crashing = 0;   // had started max_attempts times: marked failed
};

struct ApiKey {
  std::string name, tenant;
  int64_t created_ms = 0;
  std::optional<int64_t> revoked_ms;
};

// While it exists, a watch calls its `wake` whenever another process may have queued work.
class QueueWatch {
 public:
  virtual ~QueueWatch() = default;  // stops watching; `wake` is not called after it returns
};

struct StoreOptions {
  std::string db = "flashmat.db";  // a file path, or a postgresql:// URL
  size_t max_connections = 32;     // per process; more callers wait for one
  int64_t max_bytes = 0;           // SQLite only: cap on the file (0: the disk's size)
};

class Store {
 public:
  virtual ~Store() = default;

  // Looks up what an upload would hit: a replay, a duplicate or a key conflict (outcome
  // kCreated means none). Lets the caller skip decoding and queueing for repeats. Writes only
  // on a duplicate with a key: the key is then recorded for the capture it hit, as insert()
  // does, so the same key on another photo is a conflict.
  virtual InsertResult find_existing(const std::string& tenant,
                                     const std::optional<std::string>& key,
                                     const std::string& content_sha256) = 0;
  // The same checks, then the insert, atomically (also against other processes).
  virtual InsertResult insert(const NewCapture& capture) = 0;

  virtual std::optional<CaptureRecord> find(const std::string& tenant, const std::string& id) = 0;
  virtual std::optional<CaptureRecord> find_any_tenant(const std::string& id) = 0;
  // Newest first; `before_seq` = 0 starts at the newest. Returns up to `limit` records.
  virtual std::vector<CaptureRecord> list(const std::string& tenant, int limit,
                                          int64_t before_seq) = 0;
  virtual bool remove(const std::string& tenant, const std::string& id) = 0;  // false: not found

  virtual std::optional<std::vector<uint8_t>> photo(const std::string& id) = 0;
  virtual std::optional<Output> output(const std::string& id, const std::string& name) = 0;
  virtual std::optional<std::string> output_etag(const std::string& id,
                                                 const std::string& name) = 0;

  // The job queue. `worker` names the claimant uniquely across processes and machines.
  // claim: the oldest queued capture (or one whose lease ran out), now running under a lease
  // of lease_ms held by `worker`, attempts + 1; nullopt when there is none.
  virtual std::optional<CaptureRecord> claim(const std::string& worker, int64_t lease_ms,
                                             int max_attempts) = 0;
  // Each returns false, writing nothing, when the capture is gone or `worker` no longer holds
  // its lease (it ran out and another worker took the capture).
  virtual bool renew(const std::string& id, const std::string& worker, int64_t lease_ms) = 0;
  virtual bool complete(const std::string& id, const std::string& worker,
                        const std::vector<Output>& outputs, const proto::StageTimings& timings,
                        const std::string& model, bool trained,
                        const std::optional<proto::RefinementReport>& refinement) = 0;
  virtual bool fail(const std::string& id, const std::string& worker, const std::string& slug,
                    const std::string& detail, const proto::StageTimings& timings) = 0;
  virtual bool requeue(const std::string& id, const std::string& worker) = 0;  // -> queued

  // At a server's start. SQLite (one process per file): every running capture lost its
  // worker, so each goes back to queued, or to failed after max_attempts starts. PostgreSQL:
  // running captures may belong to live workers elsewhere; only lapsed leases are handled,
  // here and by every claim.
  virtual RecoveryReport recover(int max_attempts) = 0;
  // Wakes idle workers when work is queued through another process (PostgreSQL: LISTEN /
  // NOTIFY; `wake` runs on the watch's own thread). nullptr when the store has no other
  // processes to hear from (SQLite: the process's own uploads wake its workers directly).
  virtual std::unique_ptr<QueueWatch> watch_queue(std::function<void()> wake) {
    (void)wake;
    return nullptr;
  }

  virtual std::map<proto::CaptureState, int64_t> count_by_state() = 0;
  virtual int64_t count_queued() = 0;
  virtual bool writable() = 0;  // can write right now

  // API keys. Only the SHA-256 of a token is stored. Keys are only ever revoked, never
  // deleted: any_key_created() stays true once a key existed (so `--auth auto` never falls
  // back to anonymous).
  virtual void create_key(const std::string& name, const std::string& tenant,
                          const std::string& token_sha256) = 0;
  virtual bool revoke_key(const std::string& name) = 0;
  virtual std::vector<ApiKey> list_keys() = 0;
  virtual bool any_key_created() = 0;
  virtual std::optional<std::string> tenant_for_token(const std::string& token_sha256) = 0;

  // For logs: the file path, or the URL without its password.
  virtual std::string describe() const = 0;
};

bool is_postgres_url(const std::string& db);
// Opens (creating and migrating) the store `options.db` names. Throws DbError.
std::unique_ptr<Store> open_store(const StoreOptions& options);

}  // namespace flashmat::server
