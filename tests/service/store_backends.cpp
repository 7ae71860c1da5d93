#include "store_backends.h"

#include <sqlite3.h>

#include <atomic>
#include <stdexcept>

#include "pg_cluster.h"
#include "test_support.h"

namespace flashmat::test {
namespace {

class SqliteBackend final : public StoreBackend {
 public:
  std::string db() const override { return dir_ / "store.db"; }
  int schema_version() const override { return std::stoi(query("PRAGMA user_version")); }
  void set_schema_version(int version) const override {
    exec_sql("PRAGMA user_version = " + std::to_string(version));
  }
  void exec_sql(const std::string& sql) const override { query(sql); }

 private:
  std::string query(const std::string& sql) const {
    sqlite3* h = nullptr;
    if (sqlite3_open(db().c_str(), &h) != SQLITE_OK) throw std::runtime_error("sqlite3_open");
    std::string first;
    char* err = nullptr;
    int rc = sqlite3_exec(
        h, sql.c_str(),
        [](void* out, int n, char** values, char**) {
          auto* s = static_cast<std::string*>(out);
          if (s->empty() && n > 0 && values[0]) *s = values[0];
          return 0;
        },
        &first, &err);
    std::string msg = err ? err : "";
    sqlite3_free(err);
    sqlite3_close(h);
    if (rc != SQLITE_OK) throw std::runtime_error("sqlite: " + msg);
    return first;
  }
  TempDir dir_;
};

// One cluster per test program, started by the first test that needs it; a new database per
// backend, so tests never see each other's rows.
PgCluster& shared_cluster() {
  static PgCluster* cluster = new PgCluster();  // stopped by its atexit handler below
  static bool registered = [] {
    std::atexit([] { delete cluster; });
    return true;
  }();
  (void)registered;
  return *cluster;
}

class PostgresBackend final : public StoreBackend {
 public:
  PostgresBackend() {
    static std::atomic<int> counter{0};
    name_ = "store_" + std::to_string(getpid()) + "_" + std::to_string(++counter);
    shared_cluster().psql("CREATE DATABASE " + name_);
  }
  ~PostgresBackend() override {
    try {
      shared_cluster().psql("DROP DATABASE IF EXISTS " + name_ + " WITH (FORCE)");
    } catch (const std::exception&) {
      // The cluster goes at exit anyway.
    }
  }
  std::string db() const override { return shared_cluster().url(name_); }
  int schema_version() const override {
    return std::stoi(shared_cluster().psql("SELECT version FROM flashmat_schema", name_));
  }
  void set_schema_version(int version) const override {
    exec_sql("UPDATE flashmat_schema SET version = " + std::to_string(version));
  }
  void exec_sql(const std::string& sql) const override { shared_cluster().psql(sql, name_); }

 private:
  std::string name_;
};

}  // namespace

const char* store_kind_name(StoreKind kind) {
  return kind == StoreKind::kSqlite ? "SQLite" : "PostgreSQL";
}

std::unique_ptr<StoreBackend> make_backend(StoreKind kind) {
  if (kind == StoreKind::kSqlite) return std::make_unique<SqliteBackend>();
  if (!PgCluster::available()) return nullptr;
  return std::make_unique<PostgresBackend>();
}

std::string skip_reason(StoreKind kind) {
  return kind == StoreKind::kPostgres ? PgCluster::unavailable_reason() : "";
}

}  // namespace flashmat::test
