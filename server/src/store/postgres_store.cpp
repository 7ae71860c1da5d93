#include "store/postgres_store.h"

#include <poll.h>

#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>
#include <utility>

#include "store/store_common.h"

namespace flashmat::server {
namespace {

using nlohmann::json;

// Migration i takes the schema from version i to i + 1 (flashmat_schema.version). Never edit a
// released entry; append a new one. The tables mirror the SQLite store's, plus the lease.
const std::vector<std::string>& migrations() {
  static const std::vector<std::string> m = {
      R"sql(
      CREATE TABLE captures (
        seq BIGSERIAL PRIMARY KEY,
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
        model_trained BOOLEAN,
        attempts INTEGER NOT NULL DEFAULT 0,
        created_ms BIGINT NOT NULL,
        updated_ms BIGINT NOT NULL,
        started_ms BIGINT,
        finished_ms BIGINT,
        lease_owner TEXT,        -- the worker running it, while running
        lease_expires_ms BIGINT  -- database clock; past it, the next claim takes the capture
      );
      CREATE INDEX captures_by_tenant ON captures (tenant, seq);
      CREATE INDEX captures_by_state ON captures (state, seq);
      -- Identical uploads share a capture unless it failed (a retry should then run again).
      CREATE UNIQUE INDEX captures_dedup ON captures (tenant, content_sha256)
        WHERE state != 'failed';
      CREATE TABLE photos (
        capture_seq BIGINT PRIMARY KEY REFERENCES captures (seq) ON DELETE CASCADE,
        bytes BYTEA NOT NULL
      );
      CREATE TABLE outputs (
        capture_seq BIGINT NOT NULL REFERENCES captures (seq) ON DELETE CASCADE,
        name TEXT NOT NULL,
        content_type TEXT NOT NULL,
        etag TEXT NOT NULL,
        bytes BYTEA NOT NULL,
        PRIMARY KEY (capture_seq, name)
      );
      -- Photos and PNGs are compressed already: spare TOAST its compression attempt.
      ALTER TABLE photos ALTER COLUMN bytes SET STORAGE EXTERNAL;
      ALTER TABLE outputs ALTER COLUMN bytes SET STORAGE EXTERNAL;
      CREATE TABLE idempotency_keys (
        tenant TEXT NOT NULL,
        key TEXT NOT NULL,
        content_sha256 TEXT NOT NULL,
        capture_seq BIGINT NOT NULL REFERENCES captures (seq) ON DELETE CASCADE,
        created_ms BIGINT NOT NULL,
        PRIMARY KEY (tenant, key)
      );
      CREATE INDEX idempotency_by_capture ON idempotency_keys (capture_seq);
      CREATE TABLE api_keys (
        name TEXT PRIMARY KEY,
        tenant TEXT NOT NULL,
        token_sha256 TEXT NOT NULL UNIQUE,
        created_ms BIGINT NOT NULL,
        revoked_ms BIGINT
      );
      )sql",
      // 2: what the capture-time refinement did (proto RefinementReport as JSON), when asked.
      R"sql(
      ALTER TABLE captures ADD COLUMN refinement TEXT;
      )sql",
  };
  return m;
}

// Session advisory lock held while migrating: "flashmat" in ASCII. Outside the int4 range of
// hashtext(), so it never meets a tenant's insert lock.
constexpr const char* kMigrationLock = "7380973926434759028";

// The database's clock in Unix milliseconds. One clock for every server: leases must compare
// the same way wherever they are checked.
#define FLASHMAT_PG_NOW "(extract(epoch from clock_timestamp()) * 1000)::bigint"

using Params = pg::Params;

CaptureRecord read_capture(const pg::Result& r, int row) {
  CaptureRecord c;
  c.seq = r.int64(row, 0);
  c.id = r.text(row, 1);
  c.tenant = r.text(row, 2);
  c.state = proto::parse_state(r.text(row, 3)).value_or(proto::CaptureState::kFailed);
  c.params = json::parse(r.text(row, 4)).get<proto::CaptureParams>();
  c.photo = json::parse(r.text(row, 5)).get<proto::PhotoSummary>();
  c.content_sha256 = r.text(row, 6);
  c.timings = json::parse(r.text(row, 7)).get<proto::StageTimings>();
  c.error_slug = r.opt_text(row, 8);
  c.error_detail = r.opt_text(row, 9);
  c.model = r.opt_text(row, 10);
  c.model_trained = r.opt_boolean(row, 11);
  c.attempts = static_cast<int>(r.int64(row, 12));
  c.created_ms = r.int64(row, 13);
  c.updated_ms = r.int64(row, 14);
  c.started_ms = r.opt_int64(row, 15);
  c.finished_ms = r.opt_int64(row, 16);
  if (const auto refinement = r.opt_text(row, 17))
    c.refinement = json::parse(*refinement).get<proto::RefinementReport>();
  return c;
}

std::optional<CaptureRecord> first_capture(const pg::Result& r) {
  if (r.rows() == 0) return std::nullopt;
  return read_capture(r, 0);
}

std::optional<CaptureRecord> find_by(pg::Connection& c, const std::string& where,
                                     const Params& params) {
  return first_capture(
      c.exec(std::string("SELECT ") + kCaptureColumns + " FROM captures WHERE " + where, params));
}

int64_t db_now(pg::Connection& c) { return c.exec("SELECT " FLASHMAT_PG_NOW).int64(0, 0); }

// Running captures whose lease ran out after max_attempts starts: failed, not retried. SKIP
// LOCKED: a row another claimer is handling is left to it, and no two claimers wait on each
// other. Returns how many.
int64_t fail_crashing(pg::Connection& c, int max_attempts, int64_t now) {
  return c
      .exec(
          "UPDATE captures SET state = 'failed', error_slug = 'processing-crashed', "
          "error_detail = $1, finished_ms = $2, updated_ms = $2, lease_owner = NULL, "
          "lease_expires_ms = NULL WHERE seq IN (SELECT seq FROM captures WHERE state = "
          "'running' AND lease_expires_ms < $2 AND attempts >= $3 FOR UPDATE SKIP LOCKED)",
          Params().text(crash_detail(max_attempts)).int64(now).int64(max_attempts))
      .affected();
}

// Caller holds the tenant's advisory lock (or only reads).
InsertResult lookup(pg::Connection& c, const std::string& tenant,
                    const std::optional<std::string>& key, const std::string& sha) {
  if (key) {
    auto r = c.exec(
        "SELECT capture_seq, content_sha256 FROM idempotency_keys "
        "WHERE tenant = $1 AND key = $2 AND created_ms > " FLASHMAT_PG_NOW " - $3",
        Params().text(tenant).text(*key).int64(kIdempotencyTtlMs));
    if (r.rows() > 0) {
      if (r.text(0, 1) != sha) return {InsertOutcome::kKeyConflict, std::nullopt};
      if (auto found = find_by(c, "seq = $1", Params().int64(r.int64(0, 0))))
        return {InsertOutcome::kReplayed, found};
    }
  }
  auto dup = find_by(c, "tenant = $1 AND content_sha256 = $2 AND state != 'failed'",
                     Params().text(tenant).text(sha));
  if (dup) return {InsertOutcome::kDuplicate, dup};
  return {InsertOutcome::kCreated, std::nullopt};
}

void remember_key(pg::Connection& c, const std::string& tenant, const std::string& key,
                  const std::string& sha, int64_t seq, int64_t now) {
  c.exec(
      "INSERT INTO idempotency_keys (tenant, key, content_sha256, capture_seq, created_ms) "
      "VALUES ($1, $2, $3, $4, $5) ON CONFLICT (tenant, key) DO UPDATE SET "
      "content_sha256 = EXCLUDED.content_sha256, capture_seq = EXCLUDED.capture_seq, "
      "created_ms = EXCLUDED.created_ms",
      Params().text(tenant).text(key).text(sha).int64(seq).int64(now));
}

// Serialises writers of one tenant's uploads across every server until the transaction ends,
// so the lookup and the insert after it are atomic.
void lock_tenant(pg::Connection& c, const std::string& tenant) {
  c.exec("SELECT pg_advisory_xact_lock(hashtext($1))", Params().text(tenant));
}

// One UPDATE or DELETE on its own (autocommit). True when it changed a row.
bool change_one(pg::Pool& pool, const std::string& sql, const Params& params) {
  auto c = pool.acquire();
  return c->exec(sql, params).affected() > 0;
}

}  // namespace

PostgresStore::PostgresStore(const StoreOptions& options)
    : conninfo_(options.db), pool_(options.db, options.max_connections) {
  migrate();
}

namespace {

// Workers everywhere LISTEN here; whatever makes a capture claimable NOTIFYs (delivered when
// its transaction commits, never for one that rolls back).
constexpr const char* kQueueChannel = "flashmat_queue";

void notify_queue(pg::Connection& c) {
  c.exec("SELECT pg_notify($1, '')", Params().text(kQueueChannel));
}

// One connection of its own, outside the pool (a LISTEN belongs to its session), on a thread
// that waits for notifications and reconnects with backoff when the database goes away.
class PgQueueWatch final : public QueueWatch {
 public:
  PgQueueWatch(std::string conninfo, std::function<void()> wake)
      : conninfo_(std::move(conninfo)), wake_(std::move(wake)), thread_([this] { run(); }) {}
  ~PgQueueWatch() override {
    stop_.store(true);
    thread_.join();
  }

 private:
  void run() {
    std::unique_ptr<pg::Connection> c;
    auto backoff = std::chrono::milliseconds(100);
    while (!stop_.load()) {
      try {
        if (!c) {
          c = std::make_unique<pg::Connection>(conninfo_);
          c->exec_script(std::string("LISTEN ") + kQueueChannel);
          backoff = std::chrono::milliseconds(100);
          wake_();  // whatever was queued while nobody listened
        }
        pollfd fd{c->socket(), POLLIN, 0};
        poll(&fd, 1, 200);  // short: the destructor waits at most this long
        if (c->take_notifications() > 0) wake_();
        if (c->broken()) c.reset();
      } catch (const DbError&) {
        c.reset();
        for (auto until = std::chrono::steady_clock::now() + backoff;
             std::chrono::steady_clock::now() < until && !stop_.load();)
          std::this_thread::sleep_for(std::chrono::milliseconds(20));
        backoff = std::min(backoff * 2, std::chrono::milliseconds(2000));
      }
    }
  }

  const std::string conninfo_;
  const std::function<void()> wake_;
  std::atomic<bool> stop_{false};
  std::thread thread_;  // last: starts once the rest exists
};

}  // namespace

std::unique_ptr<QueueWatch> PostgresStore::watch_queue(std::function<void()> wake) {
  return std::make_unique<PgQueueWatch>(conninfo_, std::move(wake));
}

void PostgresStore::migrate() {
  const auto& steps = migrations();
  if (steps.size() != static_cast<size_t>(kSchemaVersion))
    throw std::logic_error("kSchemaVersion does not match the migrations");
  auto c = pool_.acquire();
  // A session lock rather than one transaction: a future step may need to run outside one
  // (CREATE INDEX CONCURRENTLY). Were the connection to break, the server drops the lock.
  c->exec(std::string("SELECT pg_advisory_lock(") + kMigrationLock + ")");
  struct Unlock {
    pg::Connection& c;
    ~Unlock() {
      try {
        c.exec(std::string("SELECT pg_advisory_unlock(") + kMigrationLock + ")");
      } catch (const std::exception&) {
        // Broken connection: the pool drops it, and the server the lock with it.
      }
    }
  } unlock{*c};
  // Nothing is written unless a step is due, so an up-to-date database opens read-only too (a
  // hot standby, default_transaction_read_only); writes then fail, and writable() says so.
  if (!c->exec("SELECT to_regclass('flashmat_schema') IS NOT NULL").boolean(0, 0))
    c->exec("CREATE TABLE flashmat_schema (version INT NOT NULL)");
  std::optional<int64_t> found =
      c->exec("SELECT max(version) FROM flashmat_schema").opt_int64(0, 0);
  if (!found) c->exec("INSERT INTO flashmat_schema (version) VALUES (0)");
  int64_t version = found.value_or(0);
  if (version > static_cast<int64_t>(steps.size()))
    throw DbError("database " + describe() + " has schema version " + std::to_string(version) +
                  ", newer than this build understands (" + std::to_string(steps.size()) + ")");
  for (auto v = version; v < static_cast<int64_t>(steps.size()); ++v) {
    pg::Transaction tx(*c);
    c->exec_script(steps[v]);
    c->exec("UPDATE flashmat_schema SET version = $1", Params().int64(v + 1));
    tx.commit();
  }
}

InsertResult PostgresStore::find_existing(const std::string& tenant,
                                          const std::optional<std::string>& key,
                                          const std::string& sha) {
  auto c = pool_.acquire();
  InsertResult found = lookup(*c, tenant, key, sha);
  if (found.outcome != InsertOutcome::kDuplicate || !key) return found;
  pg::Transaction tx(*c);
  lock_tenant(*c, tenant);
  found = lookup(*c, tenant, key, sha);  // again under the lock
  if (found.outcome == InsertOutcome::kDuplicate)
    remember_key(*c, tenant, *key, sha, found.capture->seq, db_now(*c));
  tx.commit();
  return found;
}

InsertResult PostgresStore::insert(const NewCapture& n) {
  if (!n.photo_bytes) throw std::invalid_argument("NewCapture without photo_bytes");
  auto c = pool_.acquire();
  pg::Transaction tx(*c);
  lock_tenant(*c, n.tenant);
  InsertResult existing = lookup(*c, n.tenant, n.idempotency_key, n.content_sha256);
  int64_t now = db_now(*c);
  if (existing.outcome != InsertOutcome::kCreated) {
    if (existing.outcome == InsertOutcome::kDuplicate && n.idempotency_key)
      remember_key(*c, n.tenant, *n.idempotency_key, n.content_sha256, existing.capture->seq, now);
    tx.commit();
    return existing;
  }
  auto created = first_capture(c->exec(
      std::string("INSERT INTO captures (id, tenant, state, params, photo_info, content_sha256, "
                  "created_ms, updated_ms) VALUES ($1, $2, 'queued', $3, $4, $5, $6, $6) "
                  "RETURNING ") +
          kCaptureColumns,
      Params()
          .text(n.id)
          .text(n.tenant)
          .text(json(n.params).dump())
          .text(json(n.photo).dump())
          .text(n.content_sha256)
          .int64(now)));
  if (!created) throw DbError("INSERT INTO captures returned no row");
  notify_queue(*c);
  c->exec("INSERT INTO photos (capture_seq, bytes) VALUES ($1, $2)",
          Params().int64(created->seq).bytes(n.photo_bytes->data(), n.photo_bytes->size()));
  if (n.idempotency_key) {
    // SKIP LOCKED: rows another tenant's insert is replacing are left to it, so concurrent
    // inserts never wait on (or deadlock over) each other's stale keys.
    c->exec(
        "DELETE FROM idempotency_keys WHERE (tenant, key) IN (SELECT tenant, key FROM "
        "idempotency_keys WHERE created_ms <= $1 FOR UPDATE SKIP LOCKED)",
        Params().int64(now - kIdempotencyTtlMs));
    remember_key(*c, n.tenant, *n.idempotency_key, n.content_sha256, created->seq, now);
  }
  tx.commit();
  return {InsertOutcome::kCreated, created};
}

std::optional<CaptureRecord> PostgresStore::find(const std::string& tenant, const std::string& id) {
  auto c = pool_.acquire();
  return find_by(*c, "id = $1 AND tenant = $2", Params().text(id).text(tenant));
}

std::optional<CaptureRecord> PostgresStore::find_any_tenant(const std::string& id) {
  auto c = pool_.acquire();
  return find_by(*c, "id = $1", Params().text(id));
}

std::vector<CaptureRecord> PostgresStore::list(const std::string& tenant, int limit,
                                               int64_t before_seq) {
  auto c = pool_.acquire();
  auto r = c->exec(std::string("SELECT ") + kCaptureColumns +
                       " FROM captures WHERE tenant = $1 AND seq < $2 ORDER BY seq DESC LIMIT $3",
                   Params()
                       .text(tenant)
                       .int64(before_seq > 0 ? before_seq : INT64_MAX)
                       .int64(limit > 0 ? limit : 0));
  std::vector<CaptureRecord> out;
  out.reserve(static_cast<size_t>(r.rows()));
  for (int i = 0; i < r.rows(); ++i) out.push_back(read_capture(r, i));
  return out;
}

bool PostgresStore::remove(const std::string& tenant, const std::string& id) {
  return change_one(pool_, "DELETE FROM captures WHERE id = $1 AND tenant = $2",
                    Params().text(id).text(tenant));
}

std::optional<std::vector<uint8_t>> PostgresStore::photo(const std::string& id) {
  auto c = pool_.acquire();
  auto r = c->exec(
      "SELECT p.bytes FROM photos p JOIN captures c ON c.seq = p.capture_seq WHERE c.id = $1",
      Params().text(id), pg::Format::kBinary);
  if (r.rows() == 0) return std::nullopt;
  return r.bytes(0, 0);
}

std::optional<Output> PostgresStore::output(const std::string& id, const std::string& name) {
  auto c = pool_.acquire();
  // Binary results: the bytes arrive as they are, not hex-encoded; text columns are the same
  // in either format.
  auto r = c->exec(
      "SELECT o.content_type, o.etag, o.bytes FROM outputs o "
      "JOIN captures c ON c.seq = o.capture_seq WHERE c.id = $1 AND o.name = $2",
      Params().text(id).text(name), pg::Format::kBinary);
  if (r.rows() == 0) return std::nullopt;
  return Output{name, r.text(0, 0), r.text(0, 1), r.bytes(0, 2)};
}

std::optional<std::string> PostgresStore::output_etag(const std::string& id,
                                                      const std::string& name) {
  auto c = pool_.acquire();
  auto r = c->exec(
      "SELECT o.etag FROM outputs o JOIN captures c ON c.seq = o.capture_seq "
      "WHERE c.id = $1 AND o.name = $2",
      Params().text(id).text(name));
  if (r.rows() == 0) return std::nullopt;
  return r.text(0, 0);
}

std::optional<CaptureRecord> PostgresStore::claim(const std::string& worker, int64_t lease_ms,
                                                  int max_attempts) {
  auto c = pool_.acquire();
  pg::Transaction tx(*c);
  int64_t now = db_now(*c);
  fail_crashing(*c, max_attempts, now);
  // SKIP LOCKED: concurrent claimers each take a different row, without waiting. A lapsed
  // lease with max_attempts starts is not taken even if it lapsed since fail_crashing ran.
  auto claimed = first_capture(c->exec(
      std::string("UPDATE captures SET state = 'running', attempts = attempts + 1, "
                  "lease_owner = $1, lease_expires_ms = $2, started_ms = $3, updated_ms = $3 "
                  "WHERE seq = (SELECT seq FROM captures WHERE state = 'queued' OR (state = "
                  "'running' AND lease_expires_ms < $3 AND attempts < $4) "
                  "ORDER BY seq LIMIT 1 FOR UPDATE SKIP LOCKED) RETURNING ") +
          kCaptureColumns,
      Params().text(worker).int64(now + lease_ms).int64(now).int64(max_attempts)));
  tx.commit();
  return claimed;
}

bool PostgresStore::renew(const std::string& id, const std::string& worker, int64_t lease_ms) {
  return change_one(pool_,
                    "UPDATE captures SET lease_expires_ms = " FLASHMAT_PG_NOW
                    " + $3 WHERE id = $1 AND state = 'running' AND lease_owner = $2",
                    Params().text(id).text(worker).int64(lease_ms));
}

bool PostgresStore::complete(const std::string& id, const std::string& worker,
                             const std::vector<Output>& outputs, const proto::StageTimings& timings,
                             const std::string& model, bool trained,
                             const std::optional<proto::RefinementReport>& refinement) {
  auto c = pool_.acquire();
  pg::Transaction tx(*c);
  // FOR UPDATE: the lease cannot pass to another worker between this check and the commit.
  auto held = c->exec(
      "SELECT seq FROM captures WHERE id = $1 AND state = 'running' AND lease_owner = $2 "
      "FOR UPDATE",
      Params().text(id).text(worker));
  if (held.rows() == 0) return false;
  int64_t seq = held.int64(0, 0);
  for (const auto& o : outputs)
    c->exec(
        "INSERT INTO outputs (capture_seq, name, content_type, etag, bytes) "
        "VALUES ($1, $2, $3, $4, $5) ON CONFLICT (capture_seq, name) DO UPDATE SET "
        "content_type = EXCLUDED.content_type, etag = EXCLUDED.etag, bytes = EXCLUDED.bytes",
        Params()
            .int64(seq)
            .text(o.name)
            .text(o.content_type)
            .text(o.etag)
            .bytes(o.bytes.data(), o.bytes.size()));
  c->exec(
      "UPDATE captures SET state = 'done', timings = $1, model = $2, model_trained = $3, "
      "finished_ms = $4, updated_ms = $4, lease_owner = NULL, lease_expires_ms = NULL, "
      "refinement = $6 WHERE seq = $5",
      Params()
          .text(json(timings).dump())
          .text(model)
          .boolean(trained)
          .int64(db_now(*c))
          .int64(seq)
          .opt_text(refinement ? std::optional<std::string>(json(*refinement).dump())
                               : std::nullopt));
  tx.commit();
  return true;
}

bool PostgresStore::fail(const std::string& id, const std::string& worker, const std::string& slug,
                         const std::string& detail, const proto::StageTimings& timings) {
  return change_one(
      pool_,
      "UPDATE captures SET state = 'failed', error_slug = $3, error_detail = $4, timings = $5, "
      "finished_ms = n.now, updated_ms = n.now, lease_owner = NULL, lease_expires_ms = NULL "
      "FROM (SELECT " FLASHMAT_PG_NOW
      " AS now) n WHERE id = $1 AND state = 'running' AND lease_owner = $2",
      Params().text(id).text(worker).text(slug).text(detail).text(json(timings).dump()));
}

bool PostgresStore::requeue(const std::string& id, const std::string& worker) {
  bool changed = change_one(pool_,
                            "UPDATE captures SET state = 'queued', updated_ms = " FLASHMAT_PG_NOW
                            ", lease_owner = NULL, lease_expires_ms = NULL "
                            "WHERE id = $1 AND state = 'running' AND lease_owner = $2",
                            Params().text(id).text(worker));
  if (changed) {
    auto c = pool_.acquire();
    notify_queue(*c);
  }
  return changed;
}

RecoveryReport PostgresStore::recover(int max_attempts) {
  auto c = pool_.acquire();
  pg::Transaction tx(*c);
  RecoveryReport report;
  int64_t now = db_now(*c);
  // Only lapsed leases: a running capture with a live lease belongs to a worker elsewhere.
  report.failed_crashing = static_cast<int>(fail_crashing(*c, max_attempts, now));
  report.requeued_running = static_cast<int>(
      c->exec("UPDATE captures SET state = 'queued', updated_ms = $1, lease_owner = NULL, "
              "lease_expires_ms = NULL WHERE seq IN (SELECT seq FROM captures WHERE state = "
              "'running' AND lease_expires_ms < $1 FOR UPDATE SKIP LOCKED)",
              Params().int64(now))
          .affected());
  report.queued = c->exec("SELECT count(*) FROM captures WHERE state = 'queued'").int64(0, 0);
  tx.commit();
  return report;
}

std::map<proto::CaptureState, int64_t> PostgresStore::count_by_state() {
  std::map<proto::CaptureState, int64_t> out = {{proto::CaptureState::kQueued, 0},
                                                {proto::CaptureState::kRunning, 0},
                                                {proto::CaptureState::kDone, 0},
                                                {proto::CaptureState::kFailed, 0}};
  auto c = pool_.acquire();
  auto r = c->exec("SELECT state, count(*) FROM captures GROUP BY state");
  for (int i = 0; i < r.rows(); ++i)
    if (auto s = proto::parse_state(r.text(i, 0))) out[*s] = r.int64(i, 1);
  return out;
}

int64_t PostgresStore::count_queued() {
  auto c = pool_.acquire();
  return c->exec("SELECT count(*) FROM captures WHERE state = 'queued'").int64(0, 0);
}

bool PostgresStore::writable() {
  try {
    // A hot standby (or a read-only session) answers reads but refuses every write.
    auto c = pool_.acquire();
    return c
        ->exec(
            "SELECT NOT pg_is_in_recovery() AND current_setting('transaction_read_only') = 'off'")
        .boolean(0, 0);
  } catch (const std::exception&) {
    return false;
  }
}

void PostgresStore::create_key(const std::string& name, const std::string& tenant,
                               const std::string& token_sha256) {
  // ON CONFLICT rather than a check first: two servers creating the same name race otherwise.
  bool created =
      change_one(pool_,
                 "INSERT INTO api_keys (name, tenant, token_sha256, created_ms) "
                 "VALUES ($1, $2, $3, " FLASHMAT_PG_NOW ") ON CONFLICT (name) DO NOTHING",
                 Params().text(name).text(tenant).text(token_sha256));
  if (!created) throw DbError("a key named '" + name + "' already exists");
}

bool PostgresStore::revoke_key(const std::string& name) {
  return change_one(pool_,
                    "UPDATE api_keys SET revoked_ms = " FLASHMAT_PG_NOW
                    " WHERE name = $1 AND revoked_ms IS NULL",
                    Params().text(name));
}

std::vector<ApiKey> PostgresStore::list_keys() {
  auto c = pool_.acquire();
  auto r = c->exec("SELECT name, tenant, created_ms, revoked_ms FROM api_keys ORDER BY name");
  std::vector<ApiKey> out;
  for (int i = 0; i < r.rows(); ++i)
    out.push_back({r.text(i, 0), r.text(i, 1), r.int64(i, 2), r.opt_int64(i, 3)});
  return out;
}

bool PostgresStore::any_key_created() {
  auto c = pool_.acquire();
  return c->exec("SELECT EXISTS (SELECT 1 FROM api_keys)").boolean(0, 0);
}

std::optional<std::string> PostgresStore::tenant_for_token(const std::string& token_sha256) {
  auto c = pool_.acquire();
  auto r = c->exec("SELECT tenant FROM api_keys WHERE token_sha256 = $1 AND revoked_ms IS NULL",
                   Params().text(token_sha256));
  if (r.rows() == 0) return std::nullopt;
  return r.text(0, 0);
}

std::unique_ptr<Store> open_postgres_store(const StoreOptions& options) {
  return std::make_unique<PostgresStore>(options);
}

}  // namespace flashmat::server
