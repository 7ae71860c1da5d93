// The capture service: HTTP API (routes in proto/openapi.yaml) over the capture store, the job
// queue and the inference workers. Handlers parse the request, call the store, the queue or the
// engine, and map results and errors to statuses; none of them runs the network.
//
// Lifecycle: construct (opens and migrates the database, requeues captures a previous process
// left running), bind(), serve() on one thread (blocks), stop() from any thread (stops
// accepting and lets in-flight requests finish), then drain() (running captures finish or go
// back to queued; the database closes with the Service).
//
// Production runs behind a reverse proxy (deploy/nginx/flashmat.conf) that terminates TLS and
// buffers slow clients; the limits here (body size, no chunked bodies, short timeouts, bounded
// threads) keep the service safe even when it is reached directly.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "flashmat/server/engine.h"
#include "flashmat/server/log.h"

namespace flashmat::server {

// What a process does: accept uploads and serve captures (api), work the store's queue
// (worker; it serves only the health endpoints), or both (all).
enum class Role { kAll, kApi, kWorker };

enum class AuthMode {
  kAuto,  // API keys required as soon as the database holds one
  kKeys,  // always required
  kNone,  // never; every capture belongs to one anonymous tenant
};

struct ServiceConfig {
  std::string host = "127.0.0.1";
  int port = 8080;  // 0: any free port (bind() returns it)
  std::string db_path = "flashmat.db";  // a SQLite file, or a postgresql:// URL (store.h)
  Role role = Role::kAll;
  int workers = 0;                    // inference workers; 0: one per core (none for api)
  int64_t lease_ms = 30000;           // a dead worker's capture runs again after this
  int poll_ms = 500;                  // idle workers look for work from other processes
  size_t queue_capacity = 64;         // queued captures before uploads get 503
  size_t max_body_bytes = 25u << 20;  // larger uploads get 413
  size_t output_cache_bytes = 64u << 20;  // recently served outputs kept in memory
  int db_connections = 0;             // the store's pool bound; 0: automatic (service.cpp)
  int64_t db_max_bytes = 0;           // cap on the database file (0: the disk's size); 507 beyond
  int64_t max_pixels = kDefaultMaxPixels;  // photos declaring more get 422
  // Memory that upload decodes may hold at once (decode_budget.h), and how long an upload
  // waits for its share before a 503 `overloaded`.
  int64_t decode_budget_bytes = int64_t(2) << 30;
  int decode_wait_ms = 5000;
  int max_resolution = proto::kDefaultMaxResolution;  // largest `resolution` parameter
  // HTTP worker threads, one per open connection. When none is free, a new connection takes
  // the thread of one that is doing least (idle keep-alive, stalled headers, a body below
  // min_body_rate); when none qualifies it waits, up to http_backlog of them, and beyond that
  // gets a 503 `overloaded` at once.
  int http_threads = 64;
  size_t http_backlog = 64;
  int header_timeout_s = 10;          // total, from a request's first byte to its last header
  int read_timeout_s = 10;            // per socket read (slow clients lose the connection)
  int write_timeout_s = 10;
  int keep_alive_timeout_s = 2;
  // A body must arrive at this average rate (bytes/s): its deadline is read_timeout_s plus
  // its declared length over this.
  int min_body_rate = 8192;
  AuthMode auth = AuthMode::kAuto;
  bool force_insecure_bind = false;  // allow a non-loopback address without API keys
  // Origins whose web pages may call the API (CORS; "*" for any); empty: CORS off.
  std::vector<std::string> cors_origins;
  int retry_after_s = 5;             // Retry-After on 503
  // A queue-full refusal waits this long before it is answered (at most 3/4 of the HTTP
  // threads at once): a client that ignores Retry-After and retries at once cannot take the
  // workers' CPU with a flood of fast refusals.
  int queue_full_delay_ms = 250;
  int drain_timeout_ms = 30000;      // grace for running captures on drain
  int max_attempts = 3;              // starts before a crashing capture is marked failed
  int max_large_captures = 1;        // WorkerOptions::max_large_captures
};

// Method and OpenAPI path template of a registered route ("GET", "/v1/captures/{id}").
struct RouteSpec {
  std::string method;
  std::string path;
};

// The anonymous tenant (auth off).
constexpr const char* kAnonymousTenant = "anonymous";

// A log sink writing one JSON object per line to stderr (thread-safe).
LogSink stderr_log_sink();

class Store;  // the capture store (private: server/src/store/store.h)

class Service {
 public:
  // Throws DbError when the database cannot be opened or migrated.
  Service(ServiceConfig config, std::unique_ptr<CaptureEngine> engine,
          LogSink log = stderr_log_sink());
  ~Service();
  Service(const Service&) = delete;
  Service& operator=(const Service&) = delete;

  // Binds the listening socket; returns the port. Throws std::runtime_error when the address
  // cannot be bound, or is not loopback while API keys are off (unless force_insecure_bind).
  int bind();
  // Starts the workers and serves until stop(). Returns false if the listener failed.
  bool serve();
  void stop();                              // safe from any thread; idempotent
  void drain();                             // after serve() returned
  bool wait_until_serving(int timeout_ms);  // for tests and supervisors

  std::vector<RouteSpec> routes() const;
  Store& store();
  const ServiceConfig& config() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace flashmat::server
