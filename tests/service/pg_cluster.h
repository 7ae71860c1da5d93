// A throwaway PostgreSQL cluster for the tests: initdb into a fresh temporary folder, a server
// on 127.0.0.1 and a free port (its socket in that folder too, so nothing touches the machine's
// own PostgreSQL), trust authentication, superuser `flashmat` and an empty database
// `flashmat`. The destructor stops it (immediate shutdown) and deletes the folder. fsync is
// off: committed writes survive a server crash (the tests' concern), not a power cut.
//
// PostgreSQL refuses to run as root: under root, initdb and pg_ctl run as the `postgres` user
// (runuser), which owns the folder. Every tool runs with a time limit; failures throw
// std::runtime_error with the tool's output and the server's log.
// Thread safety: none; one test drives a cluster. The binaries: /usr/lib/postgresql/15/bin, or
// the folder FLASHMAT_PG_BIN names.
#pragma once

#include <chrono>
#include <string>
#include <vector>

#include "test_support.h"

namespace flashmat::test {

class PgCluster {
 public:
  // Whether the binaries (and, under root, the postgres user and runuser) are there.
  static bool available();
  static std::string unavailable_reason();  // for GTEST_SKIP: what is missing, how to get it

  PgCluster();
  ~PgCluster();
  PgCluster(const PgCluster&) = delete;
  PgCluster& operator=(const PgCluster&) = delete;

  // postgresql://flashmat@127.0.0.1:PORT/DATABASE (by default the empty `flashmat`).
  std::string url(const std::string& database = "flashmat") const;
  int port() const { return port_; }
  bool running() const { return running_; }

  // kFast: the server terminates every session (clients see SQLSTATE 57P01) and shuts down
  // cleanly, as an administrator's restart does. kImmediate: every server process quits at
  // once, as in a crash; the next start() recovers from the WAL. No-op when stopped.
  enum class Shutdown { kFast, kImmediate };
  void stop(Shutdown mode = Shutdown::kFast);
  // Starts the server again on the same data and port (for outage tests). No-op when running.
  void start();

  // Runs SQL through psql as the superuser, in `database`; the rows, unaligned and without
  // headers (notices go elsewhere). Throws on any error (ON_ERROR_STOP).
  std::string psql(const std::string& sql, const std::string& database = "flashmat") const;
  std::string log() const;  // the server's log so far

 private:
  struct ToolResult {
    int code = -1;  // -1: killed at the time limit
    std::string out, err;
    std::string output() const { return out + err; }  // both, for error messages
  };
  ToolResult tool(const std::string& name, std::vector<std::string> args, bool as_server_user,
                  std::chrono::seconds limit = std::chrono::seconds(60)) const;
  void start_on(int port);
  void write_config(int port);

  TempDir dir_;
  std::string data_;
  int port_ = 0;
  bool running_ = false;
};

// At the top of a test that needs PostgreSQL.
#define FLASHMAT_SKIP_WITHOUT_POSTGRES()                                 \
  do {                                                                   \
    if (!::flashmat::test::PgCluster::available())                       \
      GTEST_SKIP() << ::flashmat::test::PgCluster::unavailable_reason(); \
  } while (0)

}  // namespace flashmat::test
