#include "store/sqlite_store.h"

#include <utility>

#include "crypto.h"
#include "store/store_common.h"

namespace flashmat::server {
namespace {

using nlohmann::json;

CaptureRecord read_capture(const Statement& st) {
  CaptureRecord r;
  r.seq = st.int64(0);
  r.id = st.text(1);
  r.tenant = st.text(2);
  r.state = proto::parse_state(st.text(3)).value_or(proto::CaptureState::kFailed);
  r.params = json::parse(st.text(4)).get<proto::CaptureParams>();
  r.photo = json::parse(st.text(5)).get<proto::PhotoSummary>();
  r.content_sha256 = st.text(6);
  r.timings = json::parse(st.text(7)).get<proto::StageTimings>();
  r.error_slug = st.opt_text(8);
  r.error_detail = st.opt_text(9);
  r.model = st.opt_text(10);
  if (!st.is_null(11)) r.model_trained = st.int64(11) != 0;
  r.attempts = static_cast<int>(st.int64(12));
  r.created_ms = st.int64(13);
  r.updated_ms = st.int64(14);
  r.started_ms = st.opt_int64(15);
  r.finished_ms = st.opt_int64(16);
  if (const auto refinement = st.opt_text(17))
    r.refinement = json::parse(*refinement).get<proto::RefinementReport>();
  return r;
}

std::optional<CaptureRecord> find_by(Connection& c, const std::string& where, const std::string& a,
                                     const std::string* b = nullptr) {
  auto st = c.prepare(std::string("SELECT ") + kCaptureColumns + " FROM captures WHERE " + where);
  st.bind(1, a);
  if (b) st.bind(2, *b);
  if (!st.step()) return std::nullopt;
  return read_capture(st);
}

std::optional<CaptureRecord> find_seq(Connection& c, int64_t seq) {
  auto st = c.prepare(std::string("SELECT ") + kCaptureColumns + " FROM captures WHERE seq = ?");
  st.bind(1, seq);
  if (!st.step()) return std::nullopt;
  return read_capture(st);
}

// One output of a capture, by capture id and output name: `columns` of outputs o, then
// read(st) on the row. Selecting columns lets output_etag skip reading the bytes.
template <typename Read>
auto find_output(Connection& c, const char* columns, const std::string& id, const std::string& name,
                 Read read) -> std::optional<decltype(read(std::declval<const Statement&>()))> {
  auto st = c.prepare(std::string("SELECT ") + columns +
                      " FROM outputs o JOIN captures c ON c.seq = o.capture_seq "
                      "WHERE c.id = ? AND o.name = ?");
  st.bind(1, id).bind(2, name);
  if (!st.step()) return std::nullopt;
  return read(st);
}

// One UPDATE or DELETE in its own write transaction, bind(st) filling its parameters. True
// when it changed a row; false when the capture is gone or not in the state the SQL expects.
template <typename Bind>
bool change_one(Pool& pool, const char* sql, Bind bind) {
  auto c = pool.acquire();
  Transaction tx(*c);
  auto st = c->prepare(sql);
  bind(st);
  st.run();
  bool changed = c->changes() > 0;
  tx.commit();
  return changed;
}

InsertResult lookup(Connection& c, const std::string& tenant, const std::optional<std::string>& key,
                    const std::string& sha) {
  if (key) {
    std::optional<int64_t> seq;
    std::string key_sha;
    {
      auto st = c.prepare(
          "SELECT capture_seq, content_sha256 FROM idempotency_keys "
          "WHERE tenant = ? AND key = ? AND created_ms > ?");
      st.bind(1, tenant).bind(2, *key).bind(3, now_ms() - kIdempotencyTtlMs);
      if (st.step()) {
        seq = st.int64(0);
        key_sha = st.text(1);
      }
    }
    if (seq) {
      if (key_sha != sha) return {InsertOutcome::kKeyConflict, std::nullopt};
      if (auto r = find_seq(c, *seq)) return {InsertOutcome::kReplayed, r};
    }
  }
  auto dup = find_by(c, "tenant = ? AND content_sha256 = ? AND state != 'failed'", tenant, &sha);
  if (dup) return {InsertOutcome::kDuplicate, dup};
  return {InsertOutcome::kCreated, std::nullopt};
}

void remember_key(Connection& c, const std::string& tenant, const std::string& key,
                  const std::string& sha, int64_t seq) {
  auto st = c.prepare(
      "INSERT OR REPLACE INTO idempotency_keys (tenant, key, content_sha256, capture_seq, "
      "created_ms) VALUES (?, ?, ?, ?, ?)");
  st.bind(1, tenant).bind(2, key).bind(3, sha).bind(4, seq).bind(5, now_ms());
  st.run();
}

// Running captures whose lease ended before `now` and that have started max_attempts times
// are marked failed: their worker died on them each time. Returns how many.
int fail_lapsed(Connection& c, int64_t now, int max_attempts) {
  auto st = c.prepare(
      "UPDATE captures SET state = 'failed', error_slug = 'processing-crashed', "
      "error_detail = ?, finished_ms = ?, updated_ms = ?, lease_owner = NULL, "
      "lease_expires_ms = NULL WHERE state = 'running' AND lease_expires_ms < ? AND attempts >= ?");
  st.bind(1, crash_detail(max_attempts));
  int64_t t = now_ms();
  st.bind(2, t).bind(3, t).bind(4, now).bind(5, max_attempts);
  st.run();
  return static_cast<int>(c.changes());
}

}  // namespace

SqliteStore::SqliteStore(const std::string& path, size_t max_connections, int64_t max_bytes)
    : pool_(path, max_connections, 8, Pool::kDefaultWait, max_bytes > 0 ? max_bytes / 4096 : 0) {
  migrate();
}

InsertResult SqliteStore::find_existing(const std::string& tenant,
                                         const std::optional<std::string>& key,
                                         const std::string& sha) {
  auto c = pool_.acquire();
  InsertResult found = lookup(*c, tenant, key, sha);
  if (found.outcome != InsertOutcome::kDuplicate || !key) return found;
  Transaction tx(*c);
  found = lookup(*c, tenant, key, sha);  // again under the write lock
  if (found.outcome == InsertOutcome::kDuplicate)
    remember_key(*c, tenant, *key, sha, found.capture->seq);
  tx.commit();
  return found;
}

InsertResult SqliteStore::insert(const NewCapture& n) {
  auto c = pool_.acquire();
  Transaction tx(*c);
  InsertResult existing = lookup(*c, n.tenant, n.idempotency_key, n.content_sha256);
  if (existing.outcome != InsertOutcome::kCreated) {
    if (existing.outcome == InsertOutcome::kDuplicate && n.idempotency_key)
      remember_key(*c, n.tenant, *n.idempotency_key, n.content_sha256, existing.capture->seq);
    tx.commit();
    return existing;
  }
  int64_t now = now_ms();
  {
    auto st = c->prepare(
        "INSERT INTO captures (id, tenant, state, params, photo_info, content_sha256, "
        "created_ms, updated_ms) VALUES (?, ?, 'queued', ?, ?, ?, ?, ?)");
    st.bind(1, n.id).bind(2, n.tenant).bind(3, json(n.params).dump()).bind(4, json(n.photo).dump());
    st.bind(5, n.content_sha256).bind(6, now).bind(7, now);
    st.run();
  }
  int64_t seq = c->last_insert_rowid();
  {
    auto st = c->prepare("INSERT INTO photos (capture_seq, bytes) VALUES (?, ?)");
    st.bind(1, seq).bind_blob(2, n.photo_bytes->data(), n.photo_bytes->size());
    st.run();
  }
  if (n.idempotency_key) {
    {
      auto st = c->prepare("DELETE FROM idempotency_keys WHERE created_ms <= ?");
      st.bind(1, now - kIdempotencyTtlMs);
      st.run();
    }
    remember_key(*c, n.tenant, *n.idempotency_key, n.content_sha256, seq);
  }
  auto created = find_seq(*c, seq);
  tx.commit();
  return {InsertOutcome::kCreated, created};
}

std::optional<CaptureRecord> SqliteStore::find(const std::string& tenant, const std::string& id) {
  auto c = pool_.acquire();
  return find_by(*c, "id = ? AND tenant = ?", id, &tenant);
}

std::optional<CaptureRecord> SqliteStore::find_any_tenant(const std::string& id) {
  auto c = pool_.acquire();
  return find_by(*c, "id = ?", id);
}

std::vector<CaptureRecord> SqliteStore::list(const std::string& tenant, int limit,
                                              int64_t before_seq) {
  auto c = pool_.acquire();
  auto st = c->prepare(std::string("SELECT ") + kCaptureColumns +
                       " FROM captures WHERE tenant = ? AND seq < ? ORDER BY seq DESC LIMIT ?");
  st.bind(1, tenant).bind(2, before_seq > 0 ? before_seq : INT64_MAX).bind(3, limit);
  std::vector<CaptureRecord> out;
  while (st.step()) out.push_back(read_capture(st));
  return out;
}

bool SqliteStore::remove(const std::string& tenant, const std::string& id) {
  return change_one(pool_, "DELETE FROM captures WHERE id = ? AND tenant = ?",
                    [&](Statement& st) { st.bind(1, id).bind(2, tenant); });
}

std::optional<std::vector<uint8_t>> SqliteStore::photo(const std::string& id) {
  auto c = pool_.acquire();
  auto st = c->prepare(
      "SELECT p.bytes FROM photos p JOIN captures c ON c.seq = p.capture_seq WHERE c.id = ?");
  st.bind(1, id);
  if (!st.step()) return std::nullopt;
  return st.blob(0);
}

std::optional<Output> SqliteStore::output(const std::string& id, const std::string& name) {
  auto c = pool_.acquire();
  return find_output(*c, "o.content_type, o.etag, o.bytes", id, name, [&](const Statement& st) {
    return Output{name, st.text(0), st.text(1), st.blob(2)};
  });
}

std::optional<std::string> SqliteStore::output_etag(const std::string& id,
                                                     const std::string& name) {
  auto c = pool_.acquire();
  return find_output(*c, "o.etag", id, name, [](const Statement& st) { return st.text(0); });
}

std::optional<CaptureRecord> SqliteStore::claim(const std::string& worker, int64_t lease_ms,
                                               int max_attempts) {
  auto c = pool_.acquire();
  int64_t now = now_ms();
  {
    // Idle workers poll: a read-only look first, so that they do not queue for the write lock
    // behind uploads when there is nothing to take.
    auto st = c->prepare(
        "SELECT EXISTS (SELECT 1 FROM captures WHERE state = 'queued' OR (state = 'running' "
        "AND lease_expires_ms < ?))");
    st.bind(1, now);
    if (st.step() && st.int64(0) == 0) return std::nullopt;
  }
  Transaction tx(*c);
  fail_lapsed(*c, now, max_attempts);
  std::optional<int64_t> seq;
  {
    auto st = c->prepare(
        "SELECT seq FROM captures WHERE state = 'queued' OR (state = 'running' AND "
        "lease_expires_ms < ?) ORDER BY seq LIMIT 1");
    st.bind(1, now);
    if (st.step()) seq = st.int64(0);
  }
  if (!seq) {
    tx.commit();  // the lapsed failures, if any
    return std::nullopt;
  }
  {
    auto st = c->prepare(
        "UPDATE captures SET state = 'running', attempts = attempts + 1, lease_owner = ?, "
        "lease_expires_ms = ?, started_ms = ?, updated_ms = ? WHERE seq = ?");
    st.bind(1, worker).bind(2, now + lease_ms).bind(3, now).bind(4, now).bind(5, *seq);
    st.run();
  }
  auto claimed = find_seq(*c, *seq);
  tx.commit();
  return claimed;
}

bool SqliteStore::renew(const std::string& id, const std::string& worker, int64_t lease_ms) {
  return change_one(pool_,
                    "UPDATE captures SET lease_expires_ms = ? WHERE id = ? AND state = 'running' "
                    "AND lease_owner = ?",
                    [&](Statement& st) { st.bind(1, now_ms() + lease_ms).bind(2, id).bind(3, worker); });
}

bool SqliteStore::complete(const std::string& id, const std::string& worker,
                           const std::vector<Output>& outputs, const proto::StageTimings& timings,
                           const std::string& model, bool trained,
                           const std::optional<proto::RefinementReport>& refinement) {
  auto c = pool_.acquire();
  Transaction tx(*c);
  std::optional<int64_t> seq;
  {
    auto st = c->prepare(
        "SELECT seq FROM captures WHERE id = ? AND state = 'running' AND lease_owner = ?");
    st.bind(1, id).bind(2, worker);
    if (st.step()) seq = st.int64(0);
  }
  if (!seq) return false;
  for (const auto& o : outputs) {
    auto st = c->prepare(
        "INSERT OR REPLACE INTO outputs (capture_seq, name, content_type, etag, bytes) "
        "VALUES (?, ?, ?, ?, ?)");
    st.bind(1, *seq).bind(2, o.name).bind(3, o.content_type).bind(4, o.etag);
    st.bind_blob(5, o.bytes.data(), o.bytes.size());
    st.run();
  }
  {
    auto st = c->prepare(
        "UPDATE captures SET state = 'done', timings = ?, model = ?, model_trained = ?, "
        "finished_ms = ?, updated_ms = ?, lease_owner = NULL, lease_expires_ms = NULL, "
        "refinement = ? WHERE seq = ?");
    int64_t now = now_ms();
    st.bind(1, json(timings).dump()).bind(2, model).bind(3, trained ? 1 : 0).bind(4, now);
    st.bind(5, now)
        .bind(6, refinement ? std::optional<std::string>(json(*refinement).dump()) : std::nullopt)
        .bind(7, *seq);
    st.run();
  }
  tx.commit();
  return true;
}

bool SqliteStore::fail(const std::string& id, const std::string& worker, const std::string& slug,
                       const std::string& detail, const proto::StageTimings& timings) {
  return change_one(
      pool_,
      "UPDATE captures SET state = 'failed', error_slug = ?, error_detail = ?, timings = ?, "
      "finished_ms = ?, updated_ms = ?, lease_owner = NULL, lease_expires_ms = NULL "
      "WHERE id = ? AND state = 'running' AND lease_owner = ?",
      [&](Statement& st) {
        int64_t now = now_ms();
        st.bind(1, slug).bind(2, detail).bind(3, json(timings).dump()).bind(4, now).bind(5, now);
        st.bind(6, id).bind(7, worker);
      });
}

bool SqliteStore::requeue(const std::string& id, const std::string& worker) {
  return change_one(pool_,
                    "UPDATE captures SET state = 'queued', updated_ms = ?, lease_owner = NULL, "
                    "lease_expires_ms = NULL WHERE id = ? AND state = 'running' AND lease_owner = ?",
                    [&](Statement& st) { st.bind(1, now_ms()).bind(2, id).bind(3, worker); });
}

RecoveryReport SqliteStore::recover(int max_attempts) {
  auto c = pool_.acquire();
  Transaction tx(*c);
  RecoveryReport report;
  int64_t now = now_ms();
  // One process per file: whatever is running lost its worker with the previous process, so
  // every lease counts as lapsed.
  report.failed_crashing = fail_lapsed(*c, INT64_MAX, max_attempts);
  {
    auto st = c->prepare(
        "UPDATE captures SET state = 'queued', updated_ms = ?, lease_owner = NULL, "
        "lease_expires_ms = NULL WHERE state = 'running'");
    st.bind(1, now);
    st.run();
    report.requeued_running = static_cast<int>(c->changes());
  }
  tx.commit();
  report.queued = count_queued();
  return report;
}

int64_t SqliteStore::count_queued() {
  auto c = pool_.acquire();
  auto st = c->prepare("SELECT COUNT(*) FROM captures WHERE state = 'queued'");
  return st.step() ? st.int64(0) : 0;
}

std::map<proto::CaptureState, int64_t> SqliteStore::count_by_state() {
  auto c = pool_.acquire();
  std::map<proto::CaptureState, int64_t> out = {{proto::CaptureState::kQueued, 0},
                                                {proto::CaptureState::kRunning, 0},
                                                {proto::CaptureState::kDone, 0},
                                                {proto::CaptureState::kFailed, 0}};
  auto st = c->prepare("SELECT state, COUNT(*) FROM captures GROUP BY state");
  while (st.step())
    if (auto s = proto::parse_state(st.text(0))) out[*s] = st.int64(1);
  return out;
}

bool SqliteStore::writable() {
  try {
    // Taking the write lock is the check; rolling back writes nothing.
    auto c = pool_.acquire();
    Transaction tx(*c);
    return true;
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace flashmat::server
