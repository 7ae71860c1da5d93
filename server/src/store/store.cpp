// open_store: the one place that picks a store implementation from `--db`.
#include "store/store.h"

#include <chrono>

#include "store/postgres_store.h"
#include "store/sqlite_store.h"

namespace flashmat::server {

int64_t now_ms() {
  using namespace std::chrono;
  return duration_cast<milliseconds>(system_clock::now().time_since_epoch()).count();
}

bool is_postgres_url(const std::string& db) {
  return db.rfind("postgresql://", 0) == 0 || db.rfind("postgres://", 0) == 0;
}

std::unique_ptr<Store> open_store(const StoreOptions& options) {
  if (is_postgres_url(options.db)) return open_postgres_store(options);
  return std::make_unique<SqliteStore>(options.db, options.max_connections, options.max_bytes);
}

}  // namespace flashmat::server
