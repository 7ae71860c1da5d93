// Private to the SQLite store. Thin RAII layer over SQLite: a connection with cached prepared statements, a statement
// binder/reader, an IMMEDIATE transaction guard and a small connection pool.
//
// Thread safety: a Connection is used by one thread at a time (the pool hands each lease to one
// thread); the Pool itself is safe for concurrent use. Every connection runs in WAL mode with
// synchronous=FULL (a committed write survives power loss, which "durable before 202" needs),
// foreign keys on and a busy timeout, so writers queue instead of failing.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <vector>

#include "store/connection_pool.h"
#include "store/store.h"  // DbError, DbFullError (SQLITE_FULL)

struct sqlite3;
struct sqlite3_stmt;

namespace flashmat::server {

class Statement {
 public:
  explicit Statement(sqlite3_stmt* stmt) : stmt_(stmt) {}
  ~Statement();  // resets and clears bindings; the connection keeps the prepared statement
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  // 1-based parameter index.
  Statement& bind(int index, int64_t value);
  Statement& bind(int index, int value) { return bind(index, static_cast<int64_t>(value)); }
  Statement& bind(int index, double value);
  Statement& bind(int index, const std::string& value);
  Statement& bind(int index, const char* value) { return bind(index, std::string(value)); }
  Statement& bind_blob(int index, const void* data, size_t size);
  Statement& bind_null(int index);
  Statement& bind(int index, const std::optional<std::string>& value);
  Statement& bind(int index, const std::optional<int64_t>& value);

  bool step();  // true while a row is available; throws DbError on failure
  void run();   // step to completion, for statements without rows

  bool is_null(int column) const;
  int64_t int64(int column) const;
  double real(int column) const;
  std::string text(int column) const;
  std::vector<uint8_t> blob(int column) const;
  std::optional<int64_t> opt_int64(int column) const;
  std::optional<std::string> opt_text(int column) const;

 private:
  sqlite3_stmt* stmt_;
};

class Connection {
 public:
  // max_pages > 0 caps the database file at that many pages (SQLite's max_page_count).
  explicit Connection(const std::string& path, int64_t max_pages = 0);
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  // A prepared statement for `sql`, compiled once per connection and reused.
  Statement prepare(const std::string& sql);
  void exec(const std::string& sql);  // one or more statements, no results
  int64_t changes() const;
  int64_t last_insert_rowid() const;
  int64_t user_version();
  sqlite3* handle() { return db_; }

 private:
  sqlite3* db_ = nullptr;
  std::unordered_map<std::string, sqlite3_stmt*> cache_;
};

// BEGIN IMMEDIATE (takes the write lock up front, so two writers never deadlock upgrading a
// read lock); rolls back unless commit() ran.
class Transaction {
 public:
  explicit Transaction(Connection& c);
  ~Transaction();
  void commit();

 private:
  Connection& c_;
  bool done_ = false;
};

// At most `max_open` connections exist at once (each holds file descriptors and a page cache);
// acquire() waits up to `wait` for one to come back, then throws DbError, as a busy database
// would.
class Pool : public ConnectionPool<Connection> {
 public:
  explicit Pool(std::string path, size_t max_open, size_t max_idle = 8,
                std::chrono::milliseconds wait = kDefaultWait, int64_t max_pages = 0);
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

}  // namespace flashmat::server
