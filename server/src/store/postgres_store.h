// The capture store on PostgreSQL: one database shared by any number of servers on any number
// of machines (store.h has the contract both stores keep).
//
// - Schema: versioned in the table flashmat_schema and migrated forward on open under a
//   session advisory lock, so servers starting together migrate once; a database from a newer
//   build is refused (DbError naming both versions).
// - Time: leases, idempotency-key ages and the record timestamps use the database's clock, so
//   servers whose clocks disagree still agree on who holds a lease.
// - Inserts: the lookup (idempotency key, then duplicate photo) and the insert run under a
//   transaction-level advisory lock on the tenant, so two servers cannot both create a capture
//   for the same upload.
// - Queue: claim takes the oldest claimable row with FOR UPDATE SKIP LOCKED, so concurrent
//   claimers never block one another nor take the same capture; renew, complete, fail and
//   requeue apply only while state = 'running' and lease_owner is the caller.
// Thread safety: safe for concurrent use (a pool of at most options.max_connections
// connections). Errors: as store.h (pg.h maps SQLSTATEs to DbError's subclasses).
#pragma once

#include <memory>
#include <string>

#include "store/pg.h"
#include "store/store.h"

namespace flashmat::server {

class PostgresStore final : public Store {
 public:
  static constexpr int kSchemaVersion = 2;

  // Connects to options.db (a postgresql:// URL, as libpq takes it) and migrates. Throws
  // DbUnavailableError when the server cannot be reached, DbError for a newer schema.
  explicit PostgresStore(const StoreOptions& options);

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
  std::unique_ptr<QueueWatch> watch_queue(std::function<void()> wake) override;

  std::map<proto::CaptureState, int64_t> count_by_state() override;
  int64_t count_queued() override;
  bool writable() override;

  void create_key(const std::string& name, const std::string& tenant,
                  const std::string& token_sha256) override;
  bool revoke_key(const std::string& name) override;
  std::vector<ApiKey> list_keys() override;
  bool any_key_created() override;
  std::optional<std::string> tenant_for_token(const std::string& token_sha256) override;

  std::string describe() const override { return pool_.description(); }

 private:
  void migrate();
  std::string conninfo_;  // for the queue watch's own connection
  pg::Pool pool_;
};

// The PostgreSQL store for options.db (a postgresql:// or postgres:// URL). Throws DbError.
std::unique_ptr<Store> open_postgres_store(const StoreOptions& options);

}  // namespace flashmat::server
