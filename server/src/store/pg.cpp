#include "store/pg.h"

#include <libpq-fe.h>

#include <cstdlib>
#include <cstring>
#include <utility>

namespace flashmat::server::pg {
namespace {

bool is_uri(const std::string& s) {
  return s.rfind("postgresql://", 0) == 0 || s.rfind("postgres://", 0) == 0;
}

bool is_secret(const std::string& keyword) {
  return keyword == "password" || keyword == "sslpassword";
}

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  return s;
}

// On one line (a log line each), cut short after `limit` bytes.
std::string one_line(const std::string& text, size_t limit = std::string::npos) {
  std::string out;
  for (char ch : text) {
    bool space = ch == ' ' || ch == '\n' || ch == '\t';
    if (space && (out.empty() || out.back() == ' ')) continue;
    out += space ? ' ' : ch;
    if (out.size() >= limit) return trim(out) + "...";
  }
  return trim(out);
}

// key=value form for a parsed conninfo, quoting values as libpq reads them.
std::string quote_value(const std::string& v) {
  if (!v.empty() && v.find_first_of(" '\\") == std::string::npos) return v;
  std::string out = "'";
  for (char ch : v) {
    if (ch == '\'' || ch == '\\') out += '\\';
    out += ch;
  }
  return out + "'";
}

}  // namespace

std::string redact_conninfo(const std::string& conninfo) {
  if (!is_uri(conninfo)) {
    char* error = nullptr;
    PQconninfoOption* options = PQconninfoParse(conninfo.c_str(), &error);
    if (error) PQfreemem(error);
    if (!options) return "(unparseable PostgreSQL connection string)";
    std::string out;
    for (auto* o = options; o->keyword; ++o) {
      if (!o->val || is_secret(o->keyword)) continue;
      if (!out.empty()) out += ' ';
      out += std::string(o->keyword) + "=" + quote_value(o->val);
    }
    PQconninfoFree(options);
    return out;
  }
  // postgresql://[user[:password]@][host][:port][,...][/dbname][?param=value&...]. The
  // credentials end at the first '@' before any '/', as libpq parses them.
  size_t start = conninfo.find("://") + 3;
  size_t p = start;
  while (p < conninfo.size() && conninfo[p] != '@' && conninfo[p] != '/') ++p;
  std::string out = conninfo.substr(0, start);
  size_t rest = start;
  if (p < conninfo.size() && conninfo[p] == '@') {
    std::string userinfo = conninfo.substr(start, p - start);
    out += userinfo.substr(0, userinfo.find(':')) + "@";
    rest = p + 1;
  }
  size_t query = conninfo.find('?', rest);
  out += conninfo.substr(rest, query == std::string::npos ? std::string::npos : query - rest);
  if (query == std::string::npos) return out;
  std::string kept;
  size_t at = query + 1;
  while (at <= conninfo.size()) {
    size_t end = conninfo.find('&', at);
    if (end == std::string::npos) end = conninfo.size();
    std::string param = conninfo.substr(at, end - at);
    if (!param.empty() && !is_secret(param.substr(0, param.find('='))))
      kept += (kept.empty() ? "" : "&") + param;
    at = end + 1;
  }
  return kept.empty() ? out : out + "?" + kept;
}

// ---- Params --------------------------------------------------------------------------------

Params& Params::text(std::string value) {
  storage_.push_back(std::move(value));
  values_.push_back(storage_.back().c_str());
  lengths_.push_back(0);
  formats_.push_back(0);
  return *this;
}

Params& Params::opt_text(const std::optional<std::string>& value) {
  return value ? text(*value) : null();
}

Params& Params::int64(int64_t value) { return text(std::to_string(value)); }

Params& Params::opt_int64(const std::optional<int64_t>& value) {
  return value ? int64(*value) : null();
}

Params& Params::boolean(bool value) { return text(value ? "true" : "false"); }

Params& Params::bytes(const void* data, size_t size) {
  if (size > static_cast<size_t>(INT32_MAX)) throw DbError("a bytea parameter over 2 GiB");
  values_.push_back(size ? static_cast<const char*>(data) : "");
  lengths_.push_back(static_cast<int>(size));
  formats_.push_back(1);
  return *this;
}

Params& Params::null() {
  values_.push_back(nullptr);
  lengths_.push_back(0);
  formats_.push_back(0);
  return *this;
}

// ---- Result --------------------------------------------------------------------------------

Result::Result(pg_result* result) : r_(result) {}

Result::~Result() {
  if (r_) PQclear(r_);
}

int Result::rows() const { return PQntuples(r_); }

int64_t Result::affected() const {
  const char* n = PQcmdTuples(r_);
  return n && *n ? std::strtoll(n, nullptr, 10) : 0;
}

bool Result::is_null(int row, int column) const { return PQgetisnull(r_, row, column) != 0; }

std::string Result::text(int row, int column) const {
  return std::string(PQgetvalue(r_, row, column),
                     static_cast<size_t>(PQgetlength(r_, row, column)));
}

std::optional<std::string> Result::opt_text(int row, int column) const {
  if (is_null(row, column)) return std::nullopt;
  return text(row, column);
}

int64_t Result::int64(int row, int column) const {
  if (is_null(row, column)) throw DbError("unexpected NULL in column " + std::to_string(column));
  const char* v = PQgetvalue(r_, row, column);
  if (PQfformat(r_, column) == 1) {  // big-endian int2, int4 or int8
    int length = PQgetlength(r_, row, column);
    if (length != 2 && length != 4 && length != 8)
      throw DbError("column " + std::to_string(column) + " is not an integer");
    uint64_t u = 0;
    for (int i = 0; i < length; ++i) u = (u << 8) | static_cast<unsigned char>(v[i]);
    if (length == 2) return static_cast<int16_t>(u);
    if (length == 4) return static_cast<int32_t>(u);
    return static_cast<int64_t>(u);
  }
  char* end = nullptr;
  int64_t n = std::strtoll(v, &end, 10);
  if (end == v || *end != '\0')
    throw DbError("column " + std::to_string(column) + " is not an integer");
  return n;
}

std::optional<int64_t> Result::opt_int64(int row, int column) const {
  if (is_null(row, column)) return std::nullopt;
  return int64(row, column);
}

bool Result::boolean(int row, int column) const {
  if (is_null(row, column)) throw DbError("unexpected NULL in column " + std::to_string(column));
  const char* v = PQgetvalue(r_, row, column);
  return PQfformat(r_, column) == 1 ? v[0] != 0 : v[0] == 't';
}

std::optional<bool> Result::opt_boolean(int row, int column) const {
  if (is_null(row, column)) return std::nullopt;
  return boolean(row, column);
}

std::vector<uint8_t> Result::bytes(int row, int column) const {
  const auto* v = reinterpret_cast<const unsigned char*>(PQgetvalue(r_, row, column));
  if (PQfformat(r_, column) == 1) return {v, v + PQgetlength(r_, row, column)};
  size_t size = 0;
  unsigned char* decoded = PQunescapeBytea(v, &size);
  if (!decoded) throw DbError("could not decode a bytea column (out of memory)");
  std::vector<uint8_t> out(decoded, decoded + size);
  PQfreemem(decoded);
  return out;
}

// ---- Connection ----------------------------------------------------------------------------

Connection::Connection(const std::string& conninfo) {
  // Defaults before dbname, which the URL's own settings override: a bounded connect, and
  // keepalives that notice a vanished server in about a minute instead of the kernel's hours.
  // client_encoding comes after it, forced: the store reads and writes UTF-8 JSON.
  const std::pair<const char*, const char*> settings[] = {
      {"connect_timeout", "10"},    {"keepalives", "1"},
      {"keepalives_idle", "30"},    {"keepalives_interval", "10"},
      {"keepalives_count", "3"},    {"fallback_application_name", "flashmat-server"},
      {"dbname", conninfo.c_str()}, {"client_encoding", "UTF8"},
  };
  std::vector<const char*> keywords, values;
  for (const auto& [keyword, value] : settings) {
    keywords.push_back(keyword);
    values.push_back(value);
  }
  keywords.push_back(nullptr);
  values.push_back(nullptr);
  conn_ = PQconnectdbParams(keywords.data(), values.data(), /*expand_dbname=*/1);
  if (!conn_) throw DbUnavailableError("cannot connect to PostgreSQL: out of memory");
  if (const char* pass = PQpass(conn_)) password_ = pass;
  if (PQstatus(conn_) != CONNECTION_OK) {
    std::string message = one_line(redact(PQerrorMessage(conn_)));
    PQfinish(conn_);
    conn_ = nullptr;
    throw DbUnavailableError("cannot connect to " + redact_conninfo(conninfo) + ": " + message);
  }
  // The default processor prints the server's notices and warnings on stderr, which is the
  // server's JSON log; nothing the store runs needs them.
  PQsetNoticeProcessor(
      conn_, [](void*, const char*) {}, nullptr);
}

Connection::~Connection() {
  if (conn_) PQfinish(conn_);
}

Result Connection::exec(const std::string& sql, const Params& params, Format results) {
  auto found = prepared_.find(sql);
  if (found == prepared_.end()) {
    std::string name = "flashmat_" + std::to_string(prepared_.size());
    PGresult* p = PQprepare(conn_, name.c_str(), sql.c_str(), params.size(), nullptr);
    if (!p || PQresultStatus(p) != PGRES_COMMAND_OK) fail(p, sql);
    PQclear(p);
    found = prepared_.emplace(sql, std::move(name)).first;
  }
  PGresult* r = PQexecPrepared(conn_, found->second.c_str(), params.size(), params.values(),
                               params.lengths(), params.formats(), static_cast<int>(results));
  ExecStatusType status = r ? PQresultStatus(r) : PGRES_FATAL_ERROR;
  if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK) fail(r, sql);
  return Result(r);
}

void Connection::exec_script(const std::string& sql) {
  PGresult* r = PQexec(conn_, sql.c_str());
  ExecStatusType status = r ? PQresultStatus(r) : PGRES_FATAL_ERROR;
  if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK) fail(r, sql);
  PQclear(r);
}

bool Connection::broken() const { return PQstatus(conn_) != CONNECTION_OK; }

int Connection::socket() const { return PQsocket(conn_); }

int Connection::take_notifications() {
  PQconsumeInput(conn_);
  int count = 0;
  while (PGnotify* n = PQnotifies(conn_)) {
    PQfreemem(n);
    ++count;
  }
  return count;
}

bool Connection::alive() {
  // libpq's socket is non-blocking: this reads only what has arrived. A server that shut down
  // sent an error (handed to the notice processor while idle) and closed the socket; the
  // second read sees the close and marks the connection bad.
  for (int i = 0; i < 2 && !broken(); ++i) PQconsumeInput(conn_);
  return reusable();
}

bool Connection::reusable() const {
  return !broken() && PQtransactionStatus(conn_) == PQTRANS_IDLE;
}

void Connection::fail(pg_result* r, const std::string& sql) {
  const char* state_field = r ? PQresultErrorField(r, PG_DIAG_SQLSTATE) : nullptr;
  const char* primary = r ? PQresultErrorField(r, PG_DIAG_MESSAGE_PRIMARY) : nullptr;
  std::string state = state_field ? state_field : "";
  std::string message = primary ? primary : PQerrorMessage(conn_);
  if (r) PQclear(r);
  // The statement's start tells which one failed; its parameters are never shown.
  std::string text = "PostgreSQL: " + one_line(redact(message)) +
                     (state.empty() ? "" : " (SQLSTATE " + state + ")") +
                     " in: " + one_line(sql, 80);
  // A lost connection often comes without a SQLSTATE: libpq only sees the socket close.
  if (broken() || state.rfind("08", 0) == 0 || state == "57P01" || state == "57P02" ||
      state == "57P03")
    throw DbUnavailableError(text);
  if (state.rfind("53", 0) == 0) throw DbFullError(text);
  throw DbError(text);
}

std::string Connection::redact(std::string message) const {
  // Very short passwords are left: scrubbing every "a" would garble the message, and no
  // libpq message quotes a password anyway; this is a second line of defence.
  if (password_.size() < 4) return message;
  for (size_t at = message.find(password_); at != std::string::npos;
       at = message.find(password_, at))
    message.replace(at, password_.size(), "***");
  return message;
}

// ---- Transaction ---------------------------------------------------------------------------

Transaction::Transaction(Connection& c) : c_(c) { c_.exec("BEGIN"); }

Transaction::~Transaction() {
  if (done_) return;
  try {
    c_.exec("ROLLBACK");
  } catch (const std::exception&) {
    // The connection broke: the server rolls back on its own, and the pool drops it.
  }
}

void Transaction::commit() {
  done_ = true;  // even if COMMIT fails: the transaction is over either way
  c_.exec("COMMIT");
}

// ---- Pool ----------------------------------------------------------------------------------

Pool::Pool(std::string conninfo, size_t max_open, std::chrono::milliseconds wait)
    : ConnectionPool<Connection>(
          max_open, max_open, wait,
          {[conninfo] { return std::make_unique<Connection>(conninfo); },
           [](Connection& c) { return c.reusable(); }, [](Connection& c) { return c.alive(); },
           [](const std::string& why) -> void {
             throw DbUnavailableError("PostgreSQL: " + why);
           }}),
      description_(redact_conninfo(conninfo)) {}

}  // namespace flashmat::server::pg
