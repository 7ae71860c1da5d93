// Fresh stores of each kind for the shared store suite and the service tests: a SQLite file
// in a temporary folder, or a new database in a throwaway PostgreSQL cluster that the test
// program starts once (pg_cluster.h) and stops at exit.
#pragma once

#include <memory>
#include <string>

#include "store/store.h"

namespace flashmat::test {

enum class StoreKind { kSqlite, kPostgres };
const char* store_kind_name(StoreKind kind);

// One store's location; open() may be called any number of times (each a separate handle
// with its own connections, as separate server processes would have).
class StoreBackend {
 public:
  virtual ~StoreBackend() = default;
  virtual std::string db() const = 0;  // what --db takes
  std::unique_ptr<server::Store> open() const { return server::open_store({db()}); }
  virtual int schema_version() const = 0;
  virtual void set_schema_version(int version) const = 0;
  virtual void exec_sql(const std::string& sql) const = 0;
};

// nullptr when the kind cannot run here (PostgreSQL not installed): see skip_reason.
std::unique_ptr<StoreBackend> make_backend(StoreKind kind);
std::string skip_reason(StoreKind kind);

}  // namespace flashmat::test
