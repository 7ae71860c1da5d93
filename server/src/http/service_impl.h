// Private to the service: the state behind flashmat::server::Service, shared by the route
// files (capture_routes.cpp, output_routes.cpp, health_routes.cpp) and service.cpp.
#pragma once

#include <httplib.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <mutex>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "flashmat/server/engine.h"
#include "flashmat/server/service.h"
#include "http/connection_guard.h"
#include "http/cors.h"
#include "http/decode_budget.h"
#include "http/output_cache.h"
#include "http/problem.h"
#include "jobs/job_queue.h"
#include "jobs/worker_pool.h"
#include "metrics.h"
#include "store/store.h"

namespace flashmat::server {

using Clock = std::chrono::steady_clock;

// Request header bounds (431 beyond): far above what a browser, curl or the proxy sends.
constexpr size_t kMaxHeaderFields = 100;
constexpr size_t kMaxHeaderBytes = 64 * 1024;
// How long a write refused for lack of space keeps /readyz not ready.
constexpr int64_t kStorageFullHoldMs = 10000;

// Per-request state. cpp-httplib runs a request's pre-routing handler, route handler, error
// handler and logger on the same thread, one request at a time, so a thread-local suffices.
struct RequestContext {
  bool active = false;
  Clock::time_point start;
  std::string request_id;
  std::string route = "unmatched";  // OpenAPI template, the metrics label
  std::string tenant;
  std::string capture;    // capture id the request touched, for the access log
  int64_t bytes_in = -1;  // body bytes read by a content reader (req.body is empty then)
};
RequestContext& request_context();

// Path parameters in template order ({id}, {map}, ...), from the route's own match (so the
// pre-routing handler can dispatch bodyless DELETEs itself).
using PathParams = std::vector<std::string>;
using Handler = std::function<void(const httplib::Request&, httplib::Response&, const PathParams&)>;

// A handler that reads the body itself (uploads): cpp-httplib has not read it yet.
using ReaderHandler = std::function<void(const httplib::Request&, httplib::Response&,
                                         const PathParams&, const httplib::ContentReader&)>;

struct Route {
  RouteSpec spec;
  std::regex pattern;
  bool authenticated = true;
  Handler handler;  // one of the two is set
  ReaderHandler reader_handler;
};

struct Service::Impl {
  Impl(ServiceConfig c, std::unique_ptr<CaptureEngine> e, LogSink l);

  // Setup (service.cpp).
  void configure_http();
  // cpp-httplib's own refusals (no route, bad framing, too large) as problems, 405 with Allow.
  httplib::Server::HandlerResponse answer_library_error(const httplib::Request& req,
                                                        httplib::Response& res);
  // An exception out of a handler: logged, answered 500 "internal".
  void answer_exception(const httplib::Request& req, httplib::Response& res, std::exception_ptr ep);
  void route(const std::string& method, const std::string& path, bool authenticated, Handler h);
  void route_with_reader(const std::string& path, bool authenticated, ReaderHandler h);  // POST
  void register_capture_routes();  // capture_routes.cpp, with its handlers:
  void create_capture(const httplib::Request& req, httplib::Response& res,
                      const httplib::ContentReader& reader);  // POST /v1/captures
  void list_captures(const httplib::Request& req, httplib::Response& res);
  // Refuses new work while draining or when the queue is full; else reserves a queue slot.
  void admit_upload();
  // Validates the photo (within the decode budget), gives the capture its id and stores it;
  // commits the queue reservation when it is new, cancels it otherwise or on any error.
  InsertResult insert_capture(NewCapture capture, const std::vector<uint8_t>& photo,
                              const std::string& content_type);
  void register_output_routes();   // output_routes.cpp, with its handlers:
  void serve_output(const httplib::Request& req, httplib::Response& res, const std::string& id,
                    const std::string& name);  // a stored output, with its ETag
  void serve_derived_map(const httplib::Request& req, httplib::Response& res,
                         const std::string& id, const std::string& map);  // height, ao
  void serve_maps_zip(const httplib::Request& req, httplib::Response& res, const std::string& id);
  void serve_export(const httplib::Request& req, httplib::Response& res, const std::string& id);
  void serve_render(const httplib::Request& req, httplib::Response& res, const std::string& id);
  void register_health_routes();   // health_routes.cpp
  void register_web_routes();      // web_routes.cpp

  // Per request (service.cpp).
  void begin_request(const httplib::Request& req, httplib::Response& res);
  // A problem for a request whose body must not be read (bad framing, far too large); the
  // connection is then closed. `before_body`: from the 100-continue handler.
  std::optional<ApiError> check_framing(const httplib::Request& req, bool before_body) const;
  std::string authenticate(const httplib::Request& req);
  void write_problem(httplib::Response& res, const ApiError& error,
                     const std::string& instance) const;
  void log_request(const httplib::Request& req, const httplib::Response& res);
  // Runs a route: sets the context, authenticates, maps exceptions to problems.
  void run_route(const Route& route, const httplib::Request& req, httplib::Response& res,
                 const PathParams& params, const httplib::ContentReader* reader);
  bool dispatch_bodyless(const httplib::Request& req, httplib::Response& res);
  bool derived_not_modified(const httplib::Request& req, httplib::Response& res,
                            const std::string& id, const std::string& kind,
                            const std::vector<std::string>& names);
  // Delays a queue-full refusal by queue_full_delay_ms unless 3/4 of the HTTP threads
  // already wait so.
  void pace_refusal();
  // The methods the routes matching `path` take (with HEAD for GET, and OPTIONS); empty when
  // no route matches.
  std::vector<std::string> allowed_methods(const std::string& path) const;
  // OPTIONS: the methods the path's routes take, and the CORS preflight answer (cors.h).
  void answer_options_for(const httplib::Request& req, httplib::Response& res);

  // Shared by routes.
  proto::CaptureResource resource(const CaptureRecord& r) const;
  CaptureRecord find_capture(const std::string& id);  // for the request's tenant, else 404
  proto::Readiness readiness();

  ServiceConfig config;
  std::unique_ptr<CaptureEngine> engine;
  LogSink log;
  std::unique_ptr<Store> owned_store;
  Store& store;
  JobQueue queue;
  OutputCache outputs{store, config.output_cache_bytes};  // read them through this (its header)
  Metrics metrics;
  WorkerPool workers;
  std::unique_ptr<QueueWatch> queue_watch;  // work queued by other servers wakes ours
  DecodeBudget decode_budget{config.decode_budget_bytes};
  ConnectionTable connections;  // the HTTP threads' clients (connection_guard.h)
  GuardedHttpServer http;
  std::vector<Route> routes;
  std::atomic<bool> accepting{true};
  std::atomic<bool> serving{false};
  std::atomic<bool> stopped{false};
  std::atomic<int64_t> storage_full_ms{0};  // when a write was last refused for lack of space
  std::atomic<int> pacing{0};               // queue-full refusals waiting (pace_refusal)
  bool bound = false;
};

// Helpers for handlers.
// See service.cpp: send the response, then close the connection (its body was not read).
void close_after_response(httplib::Response& res);
void send_json(httplib::Response& res, int status, const nlohmann::json& body);
std::string dump_json(const nlohmann::json& body);  // never throws on invalid UTF-8
// The two body refusals, built once: a chunked body (411) and a declared length over the limit
// (413), wherever they are found (framing checks, the upload route).
ApiError chunked_body_refusal();
ApiError too_large_refusal(const std::string& declared_length, size_t limit);
// Throws length-required for a chunked upload, after draining a bounded part of its body.
[[noreturn]] void refuse_chunked_upload(httplib::Response& res,
                                        const httplib::ContentReader& reader);
std::string header(const httplib::Request& req, const char* name);
using proto::printable;  // what of a client's text may be echoed in a detail
// If-None-Match matches `etag` (weak comparison, RFC 9110 13.1.2): answer 304.
bool not_modified(const httplib::Request& req, const std::string& etag);
// Refuses query parameters other than `allowed` (typos must not pass silently).
void check_query(const httplib::Request& req, const std::vector<std::string>& allowed);

}  // namespace flashmat::server
