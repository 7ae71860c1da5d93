// The SQLite store (store.h): one file beside one server process. The schema is versioned with
// `PRAGMA user_version` and migrated forward on open; a file from a newer build is refused.
//
// Every write is one IMMEDIATE transaction that has committed (synchronous=FULL) when the call
// returns, so an upload acknowledged with 202 survives kill -9 and power loss.
// Thread safety: safe for concurrent use from any number of threads (a pool of connections;
// SQLite serialises writers, the busy timeout queues them). One process per file: recover()
// treats every running capture as orphaned.
#pragma once

#include <string>

#include "store/sqlite.h"
#include "store/store.h"

namespace flashmat::server {

class SqliteStore final : public Store {
 public:
  static constexpr int kSchemaVersion = 3;

  // Opens (creating if needed) and migrates. Throws DbError. At most `max_connections` are open
  // at once; more callers wait for one (see Pool). max_bytes > 0 caps the database file (a
  // quota; writes beyond throw DbFullError, as on a full disk).
  explicit SqliteStore(const std::string& path,
                       size_t max_connections = StoreOptions{}.max_connections,
                       int64_t max_bytes = 0);

  InsertResult find_existing(const std::string& tenant, const std::optional<std::string>& key,
                             const std::string& content_sha256) override;
  InsertResult insert(const NewCapture& capture) override;

  std::optional<CaptureRecord> find(const std::string& tenant, const std::string& id) override;
  std::optional<CaptureRecord> find_any_tenant(const std::string& id) override;
  std::vector<CaptureRecord> list(const std::string& tenant, int limit,
                                  int64_t before_seq) override;
  bool remove(const std::string& tenant, const std::string& id) override;

  std::optional<std::vector<uint8_t>> photo(const std::string& id) override;
  std::optional<Output> output(const std::string& id, const std::string& name) override;
  std::optional<std::string> output_etag(const std::string& id, const std::string& name) override;

  std::optional<CaptureRecord> claim(const std::string& worker, int64_t lease_ms,
                                     int max_attempts) override;
  bool renew(const std::string& id, const std::string& worker, int64_t lease_ms) override;
  bool complete(const std::string& id, const std::string& worker,
                const std::vector<Output>& outputs, const proto::StageTimings& timings,
                const std::string& model, bool trained,
                const std::optional<proto::RefinementReport>& refinement) override;
  bool fail(const std::string& id, const std::string& worker, const std::string& slug,
            const std::string& detail, const proto::StageTimings& timings) override;
  bool requeue(const std::string& id, const std::string& worker) override;
  RecoveryReport recover(int max_attempts) override;

  std::map<proto::CaptureState, int64_t> count_by_state() override;
  int64_t count_queued() override;
  bool writable() override;

  void create_key(const std::string& name, const std::string& tenant,
                  const std::string& token_sha256) override;
  bool revoke_key(const std::string& name) override;
  std::vector<ApiKey> list_keys() override;
  bool any_key_created() override;
  std::optional<std::string> tenant_for_token(const std::string& token_sha256) override;

  std::string describe() const override { return pool_.path(); }

 private:
  void migrate();
  Pool pool_;
};

}  // namespace flashmat::server
