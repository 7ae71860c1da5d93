// Thin RAII layer over libpq for the PostgreSQL store: a connection, parameterised queries
// (text parameters, binary bytea), a result reader, a transaction guard and a bounded pool.
//
// Thread safety: a Connection is used by one thread at a time (the pool leases each to one
// thread); the Pool is safe for concurrent use.
// Ownership: a Result owns its PGresult, a Connection its PGconn; Params copies text values
// but only points at bytea values, which must outlive the exec() they are passed to.
// Errors: everything throws DbError (store.h). DbUnavailableError when the server cannot be
// reached or the connection broke (connect failures, SQLSTATE class 08, 57P01-57P03);
// DbFullError for SQLSTATE class 53 (disk full and other exhausted resources). Messages carry
// the server's primary message and SQLSTATE, never the password.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "store/connection_pool.h"
#include "store/store.h"

struct pg_conn;    // PGconn
struct pg_result;  // PGresult

namespace flashmat::server::pg {

// The connection string with any password (and sslpassword) removed: for logs and errors.
std::string redact_conninfo(const std::string& conninfo);

// Query parameters, $1 first. Text values are copied; bytes() only points at the caller's
// buffer (no copy of multi-megabyte photos), sent in binary format.
class Params {
 public:
  Params() = default;
  Params(const Params&) = delete;  // values_ points into storage_
  Params& operator=(const Params&) = delete;

  Params& text(std::string value);
  Params& opt_text(const std::optional<std::string>& value);
  Params& int64(int64_t value);
  Params& opt_int64(const std::optional<int64_t>& value);
  Params& boolean(bool value);
  Params& bytes(const void* data, size_t size);
  Params& null();

  int size() const { return static_cast<int>(values_.size()); }
  const char* const* values() const { return values_.data(); }
  const int* lengths() const { return lengths_.data(); }
  const int* formats() const { return formats_.data(); }

 private:
  std::deque<std::string> storage_;  // a deque: growing it keeps earlier values in place
  std::vector<const char*> values_;
  std::vector<int> lengths_, formats_;
};

// Whether result columns come back as text or in PostgreSQL's binary format. Binary is for
// bytea (no hex encoding, half the bytes); the readers below handle both, for text, bytea,
// int2/4/8 and bool columns.
enum class Format { kText = 0, kBinary = 1 };

class Result {
 public:
  explicit Result(pg_result* result);
  ~Result();
  Result(Result&& other) noexcept : r_(other.r_) { other.r_ = nullptr; }
  Result(const Result&) = delete;
  Result& operator=(const Result&) = delete;
  Result& operator=(Result&&) = delete;

  int rows() const;
  int64_t affected() const;  // rows an INSERT, UPDATE or DELETE changed

  bool is_null(int row, int column) const;
  std::string text(int row, int column) const;
  std::optional<std::string> opt_text(int row, int column) const;
  int64_t int64(int row, int column) const;
  std::optional<int64_t> opt_int64(int row, int column) const;
  bool boolean(int row, int column) const;
  std::optional<bool> opt_boolean(int row, int column) const;
  std::vector<uint8_t> bytes(int row, int column) const;

 private:
  pg_result* r_;
};

class Connection {
 public:
  // `conninfo` is a postgresql:// URL or key=value string, as libpq takes it. Throws
  // DbUnavailableError when the server cannot be reached or refuses the login.
  explicit Connection(const std::string& conninfo);
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  // One statement with $n parameters, prepared on this connection the first time it runs
  // (the store runs a handful of statements over and over: parsing and planning once each
  // saves the server that work on every request).
  Result exec(const std::string& sql, const Params& params = {}, Format results = Format::kText);
  // Several statements, no parameters (migrations).
  void exec_script(const std::string& sql);

  bool broken() const;  // the connection is lost (PQstatus is not CONNECTION_OK)
  // Reads what the server sent while the connection sat idle (without blocking): false when
  // it was closed meanwhile (a server restart, pg_terminate_backend). A peer that vanished
  // silently is only noticed by the next statement or the TCP keepalives.
  bool alive();
  bool reusable() const;  // connected and not left inside a transaction: fit for the pool
  int socket() const;     // to wait for input (LISTEN)
  // Reads what has arrived (without blocking) and returns how many notifications it held.
  int take_notifications();

 private:
  [[noreturn]] void fail(pg_result* result, const std::string& sql);
  std::string redact(std::string message) const;

  pg_conn* conn_ = nullptr;
  std::string password_;  // only to scrub it from messages
  std::unordered_map<std::string, std::string> prepared_;  // SQL -> statement name
};

// BEGIN on construction; ROLLBACK in the destructor unless commit() ran. READ COMMITTED (the
// server's default): the store takes the locks it needs explicitly (row locks, advisory
// locks), so no statement has to be retried for a serialisation failure.
class Transaction {
 public:
  explicit Transaction(Connection& c);
  ~Transaction();
  Transaction(const Transaction&) = delete;
  Transaction& operator=(const Transaction&) = delete;
  void commit();

 private:
  Connection& c_;
  bool done_ = false;
};

// At most `max_open` connections exist at once; acquire() waits up to `wait` for one to come
// back, then throws DbUnavailableError. A connection that broke is closed when it comes back,
// and an idle one the server closed meanwhile is closed when next acquired (Connection::alive),
// so after a PostgreSQL restart the pool reconnects without failing a caller.
class Pool : public ConnectionPool<Connection> {
 public:
  explicit Pool(std::string conninfo, size_t max_open,
                std::chrono::milliseconds wait = kDefaultWait);
  const std::string& description() const { return description_; }  // conninfo, redacted

 private:
  std::string description_;
};

}  // namespace flashmat::server::pg
