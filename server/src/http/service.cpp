// Service setup and the per-request plumbing: framing checks before any body is read, request
// ids, route dispatch, authentication, the access log and metrics.
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>

#include <cctype>
#include <cstdio>
#include <iostream>
#include <thread>

#include "crypto.h"
#include "http/service_impl.h"

namespace flashmat::server {
namespace {

bool valid_request_id(const std::string& id) {
  if (id.empty() || id.size() > 64) return false;
  for (char c : id)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_' && c != '.')
      return false;
  return true;
}

// The bytes a response sends: its body, or what its content provider (a streamed download)
// declared. cpp-httplib 0.11 keeps the latter only in a private-by-convention member; this
// file is the one that reads it.
size_t response_bytes(const httplib::Response& res) {
  return res.body.empty() ? res.content_length_ : res.body.size();
}

bool expects_body(const std::string& method) {
  return method == "POST" || method == "PUT" || method == "PATCH" || method == "DELETE";
}

// OpenAPI template -> regex: "{name}" matches one non-empty segment, the rest is literal.
std::string template_pattern(const std::string& path, bool capture) {
  std::string re;
  for (size_t i = 0; i < path.size(); ++i) {
    char c = path[i];
    if (c == '{') {
      i = path.find('}', i);
      re += capture ? "([^/]+)" : "[^/]+";
    } else if (std::isalnum(static_cast<unsigned char>(c)) || c == '/' || c == '_' || c == '-') {
      re += c;
    } else {
      re += '\\';
      re += c;
    }
  }
  return re;
}

// The store's connection cap: each HTTP thread and worker holds at most one at a time, plus a
// few for startup and the drain.
// SQLite: one connection per thread that may use it, so none waits for another (SQLite
// queues the writers itself). PostgreSQL: a small bound, because every server's pool counts
// against the database's max_connections (100 by default) and a few connections keep up with
// many threads there; callers beyond it wait for one.
constexpr size_t kPostgresConnections = 16;

size_t store_connections(const ServiceConfig& c) {
  if (c.db_connections > 0) return static_cast<size_t>(c.db_connections);
  if (is_postgres_url(c.db_path)) return kPostgresConnections;
  int workers = c.workers > 0 ? c.workers : static_cast<int>(std::thread::hardware_concurrency());
  return static_cast<size_t>(std::max(1, c.http_threads) + std::max(1, workers) + 4);
}

ConnectionLimits connection_limits(const ServiceConfig& c) {
  ConnectionLimits l;
  l.header_deadline = std::chrono::seconds(c.header_timeout_s);
  l.read_timeout = std::chrono::seconds(c.read_timeout_s);
  l.write_timeout = std::chrono::seconds(c.write_timeout_s);
  l.keep_alive_idle = std::chrono::seconds(c.keep_alive_timeout_s);
  l.min_body_rate = c.min_body_rate;
  return l;
}

// The whole response of the fast 503, written before the request is read.
std::string overload_response(const ServiceConfig& c) {
  const ProblemDef& def = problem_def("overloaded");
  proto::Problem p;
  p.type = proto::problem_type(def.slug);
  p.title = def.title;
  p.status = def.status;
  p.detail = "every HTTP thread is busy; retry later";
  std::string body = dump_json(nlohmann::json(p));
  // The request is not read, so its Origin is unknown: a page can still read this refusal
  // (and its Retry-After) when any origin, or exactly one, is allowed.
  std::string cors;
  if (c.cors_origins.size() == 1)
    cors = "Access-Control-Allow-Origin: " + c.cors_origins[0] +
           "\r\nAccess-Control-Expose-Headers: Retry-After\r\n" +
           (c.cors_origins[0] == "*" ? "" : "Vary: Origin\r\n");
  return "HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/problem+json\r\n"
         "Retry-After: " + std::to_string(c.retry_after_s) + "\r\nConnection: close\r\n" +
         cors + "Content-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body;
}

}  // namespace

RequestContext& request_context() {
  thread_local RequestContext context;
  return context;
}

LogSink stderr_log_sink() {
  auto mutex = std::make_shared<std::mutex>();
  return [mutex](const nlohmann::json& event) {
    nlohmann::json line = event;
    if (!line.contains("ts")) line["ts"] = format_time(now_ms());
    std::string text = line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
    std::lock_guard<std::mutex> lock(*mutex);
    std::fprintf(stderr, "%s\n", text.c_str());
  };
}

Service::Impl::Impl(ServiceConfig c, std::unique_ptr<CaptureEngine> e, LogSink l)
    : config(std::move(c)),
      engine(std::move(e)),
      log(std::move(l)),
      owned_store(open_store({config.db_path, store_connections(config), config.db_max_bytes})),
      store(*owned_store),
      queue(config.queue_capacity),
      workers(store, queue, *engine, metrics, log,
              {config.lease_ms, config.poll_ms, config.max_attempts, config.max_large_captures}),
      connections(connection_limits(config)),
      http(connections, overload_response(config)) {
  if (config.role == Role::kApi)
    config.workers = 0;
  else if (config.workers <= 0)
    config.workers = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  RecoveryReport report = store.recover(config.max_attempts);
  if (config.workers > 0) queue_watch = store.watch_queue([this] { queue.notify(); });
  log({{"event", "recovered"},
       {"store", store.describe()},
       {"queued", report.queued},
       {"requeued_running", report.requeued_running},
       {"failed_crashing", report.failed_crashing}});
  configure_http();
}

httplib::Server::HandlerResponse Service::Impl::answer_library_error(const httplib::Request& req,
                                                                    httplib::Response& res) {
  // Errors raised inside cpp-httplib (no route, bad framing, body over the limit) come
  // without a body; ours already carry a problem.
  if (response_bytes(res) > 0)  // ours (a body, or close_after_response: a provider)
    return httplib::Server::HandlerResponse::Unhandled;
  begin_request(req, res);
  // A real path asked with a method it does not take: 405 with Allow (RFC 9110 15.5.6).
  std::vector<std::string> allowed;
  if (res.status == 404) allowed = allowed_methods(req.path);
  if (!allowed.empty()) {
    std::string allow;
    for (const auto& m : allowed) allow += (allow.empty() ? "" : ", ") + m;
    res.set_header("Allow", allow);
    res.status = 405;
  }
  std::string slug = slug_for_status(res.status);
  std::string detail = problem_def(slug).title;
  if (res.status == 404) detail = "no route for " + req.method + " " + printable(req.path);
  if (res.status == 405)
    detail = printable(req.path) + " takes " + res.get_header_value("Allow") + ", not " +
             printable(req.method);
  if (res.status == 413)
    detail = "the upload exceeds " + std::to_string(config.max_body_bytes) + " bytes";
  int status = res.status;
  write_problem(res, ApiError(slug, detail), req.path);
  res.status = status;  // keep cpp-httplib's status (e.g. 405 vs. our table)
  return httplib::Server::HandlerResponse::Handled;
}

void Service::Impl::answer_exception(const httplib::Request& req, httplib::Response& res,
                                     std::exception_ptr ep) {
  std::string what = "unknown";
  try {
    if (ep) std::rethrow_exception(ep);
  } catch (const std::exception& e) {
    what = e.what();
  } catch (...) {
  }
  log({{"event", "internal_error"}, {"request_id", request_context().request_id}, {"error", what}});
  write_problem(res, ApiError("internal", "the server failed to process the request"), req.path);
}

void Service::Impl::configure_http() {
  http.new_task_queue = [this] {
    return new AdmissionTaskQueue(connections, static_cast<size_t>(std::max(1, config.http_threads)),
                                  config.http_backlog);
  };
  http.set_payload_max_length(config.max_body_bytes);
  // Our own listening-socket options, which accepted sockets inherit. cpp-httplib's defaults
  // set SO_REUSEPORT (a second server on the same port would silently share its traffic) and
  // not TCP_NODELAY: it writes headers and body separately, so with Nagle on every small
  // response waits ~40 ms for the client's delayed ACK.
  http.set_socket_options([](socket_t sock) {
    int yes = 1;
    setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    setsockopt(sock, IPPROTO_TCP, TCP_NODELAY, &yes, sizeof yes);
  });

  http.set_expect_100_continue_handler([this](const httplib::Request& req, httplib::Response& res) {
    // Refuse before the client sends a body we would not read.
    begin_request(req, res);
    if (auto problem = check_framing(req, true)) {
      write_problem(res, *problem, req.path);
      close_after_response(res);
      return res.status;
    }
    return 100;
  });
  http.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    begin_request(req, res);
    if (auto problem = check_framing(req, false)) {
      write_problem(res, *problem, req.path);
      close_after_response(res);
      return httplib::Server::HandlerResponse::Handled;
    }
    if (req.method == "OPTIONS") {
      answer_options_for(req, res);
      return httplib::Server::HandlerResponse::Handled;
    }
    // cpp-httplib would wait for a body on a DELETE without Content-Length (curl sends none).
    if (req.method == "DELETE" && !req.has_header("Content-Length") && dispatch_bodyless(req, res))
      return httplib::Server::HandlerResponse::Handled;
    return httplib::Server::HandlerResponse::Unhandled;
  });
  http.set_error_handler(httplib::Server::HandlerWithResponse(
      [this](const httplib::Request& req, httplib::Response& res) {
        return answer_library_error(req, res);
      }));
  http.set_exception_handler(
      [this](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
        answer_exception(req, res, ep);
      });
  http.set_logger(
      [this](const httplib::Request& req, const httplib::Response& res) { log_request(req, res); });

  // A worker process answers only the health endpoints: uploads and downloads go to api ones.
  if (config.role != Role::kWorker) {
    register_capture_routes();
    register_output_routes();
    register_web_routes();
  }
  register_health_routes();
}

void Service::Impl::route(const std::string& method, const std::string& path, bool authenticated,
                          Handler h) {
  size_t index = routes.size();
  routes.push_back({{method, path},
                    std::regex(template_pattern(path, true)),
                    authenticated,
                    std::move(h),
                    nullptr});
  auto adapter = [this, index](const httplib::Request& req, httplib::Response& res) {
    const Route& r = routes[index];
    std::smatch m;
    PathParams params;
    if (std::regex_match(req.path, m, r.pattern))
      for (size_t i = 1; i < m.size(); ++i) params.push_back(m[i].str());
    run_route(r, req, res, params, nullptr);
  };
  // cpp-httplib matches its own regex against the decoded path; give it the same pattern.
  std::string re = template_pattern(path, false);
  if (method == "GET")
    http.Get(re, adapter);
  else if (method == "DELETE")
    http.Delete(re, adapter);
  else
    throw std::logic_error("unsupported method " + method);
}

void Service::Impl::route_with_reader(const std::string& path, bool authenticated,
                                      ReaderHandler h) {
  size_t index = routes.size();
  routes.push_back({{"POST", path},
                    std::regex(template_pattern(path, true)),
                    authenticated,
                    nullptr,
                    std::move(h)});
  http.Post(template_pattern(path, false),
            [this, index](const httplib::Request& req, httplib::Response& res,
                          const httplib::ContentReader& reader) {
              const Route& r = routes[index];
              std::smatch m;
              PathParams params;
              if (std::regex_match(req.path, m, r.pattern))
                for (size_t i = 1; i < m.size(); ++i) params.push_back(m[i].str());
              run_route(r, req, res, params, &reader);
            });
}

void Service::Impl::run_route(const Route& r, const httplib::Request& req, httplib::Response& res,
                              const PathParams& params, const httplib::ContentReader* reader) {
  RequestContext& ctx = request_context();
  ctx.route = r.spec.path;
  try {
    // Framing before identity: a chunked upload is a 411 whoever sends it (check_framing let
    // it through only so that this refusal can drain its body first).
    if (reader && req.has_header("Transfer-Encoding")) refuse_chunked_upload(res, *reader);
    if (r.authenticated) ctx.tenant = authenticate(req);
    if (r.reader_handler) {
      if (!reader) throw std::logic_error("upload route without a body reader");
      r.reader_handler(req, res, params, *reader);
    } else {
      r.handler(req, res, params);
    }
  } catch (const ApiError& e) {
    write_problem(res, e, req.path);
  } catch (const DbFullError& e) {
    storage_full_ms.store(now_ms());
    log({{"event", "storage_full"}, {"request_id", ctx.request_id}, {"error", e.what()}});
    write_problem(res,
                  ApiError("insufficient-storage",
                           "the server's storage is full; deleting captures frees space")
                      .header("Retry-After", std::to_string(config.retry_after_s)),
                  req.path);
  } catch (const DbUnavailableError& e) {
    log({{"event", "store_unavailable"}, {"request_id", ctx.request_id}, {"error", e.what()}});
    write_problem(res,
                  ApiError("store-unavailable",
                           "the server cannot reach its database right now; retry shortly")
                      .header("Retry-After", std::to_string(config.retry_after_s)),
                  req.path);
  } catch (const Error& e) {
    ApiError api = problem_for(e);
    if (api.slug() == "internal")
      log({{"event", "internal_error"}, {"request_id", ctx.request_id}, {"error", e.what()}});
    write_problem(res, api, req.path);
  } catch (const std::exception& e) {
    log({{"event", "internal_error"}, {"request_id", ctx.request_id}, {"error", e.what()}});
    write_problem(res, ApiError("internal", "the server failed to process the request"), req.path);
  }
}

std::vector<std::string> Service::Impl::allowed_methods(const std::string& path) const {
  std::vector<std::string> methods;
  for (const auto& r : routes) {
    if (!std::regex_match(path, r.pattern)) continue;
    if (std::find(methods.begin(), methods.end(), r.spec.method) == methods.end())
      methods.push_back(r.spec.method);
    if (r.spec.method == "GET" && std::find(methods.begin(), methods.end(), "HEAD") == methods.end())
      methods.push_back("HEAD");
  }
  if (!methods.empty()) methods.push_back("OPTIONS");
  return methods;
}

void Service::Impl::answer_options_for(const httplib::Request& req, httplib::Response& res) {
  std::vector<std::string> methods = allowed_methods(req.path);
  if (methods.empty()) {
    write_problem(res, ApiError("not-found", "no route for " + printable(req.path)), req.path);
    return;
  }
  answer_options(config.cors_origins, methods, req, res);
}

bool Service::Impl::dispatch_bodyless(const httplib::Request& req, httplib::Response& res) {
  for (const auto& r : routes) {
    if (r.spec.method != req.method) continue;
    std::smatch m;
    if (!std::regex_match(req.path, m, r.pattern)) continue;
    PathParams params;
    for (size_t i = 1; i < m.size(); ++i) params.push_back(m[i].str());
    run_route(r, req, res, params, nullptr);
    return true;
  }
  return false;
}

void Service::Impl::begin_request(const httplib::Request& req, httplib::Response& res) {
  connection_headers_parsed(req, config.max_body_bytes);  // the body's deadline starts
  RequestContext& ctx = request_context();
  if (ctx.active) return;
  ctx = RequestContext{};
  add_cors_headers(config.cors_origins, req, res);
  ctx.active = true;
  ctx.start = Clock::now();
  for (const auto& r : routes)
    if (r.spec.method == (req.method == "HEAD" ? "GET" : req.method) &&
        std::regex_match(req.path, r.pattern))
      ctx.route = r.spec.path;  // the metrics label, also for requests refused early
  std::string given = header(req, "X-Request-Id");
  ctx.request_id = valid_request_id(given) ? given : new_request_id();
  res.set_header("X-Request-Id", ctx.request_id);
  res.set_header("X-Content-Type-Options", "nosniff");
}

std::optional<ApiError> Service::Impl::check_framing(const httplib::Request& req,
                                                     bool before_body) const {
  // cpp-httplib 0.11 bounds each header line but not their number: without this, 10^6 header
  // lines are parsed and answered 200. (Their memory is spent before this check; the proxy in
  // front caps them earlier, deploy/nginx.)
  if (req.headers.size() > kMaxHeaderFields)
    return ApiError("header-fields-too-large",
                    "the request has " + std::to_string(req.headers.size()) +
                        " header fields; the limit is " + std::to_string(kMaxHeaderFields));
  size_t header_bytes = 0;
  for (const auto& [name, value] : req.headers) header_bytes += name.size() + value.size() + 4;
  if (header_bytes > kMaxHeaderBytes)
    return ApiError("header-fields-too-large",
                    "the request's header fields total " + std::to_string(header_bytes) +
                        " bytes; the limit is " + std::to_string(kMaxHeaderBytes));
  bool has_te = req.has_header("Transfer-Encoding");
  bool has_cl = req.has_header("Content-Length");
  // Framing the server and a proxy could read differently (request smuggling): cpp-httplib
  // would use the first of several Content-Length values. Identical repeats are allowed
  // (RFC 9110, 8.6).
  const size_t cl_count = req.get_header_value_count("Content-Length");
  for (size_t i = 1; i < cl_count; ++i) {
    if (req.get_header_value("Content-Length", i) != req.get_header_value("Content-Length", 0))
      return ApiError("bad-request", "the request has several different Content-Length headers");
  }
  if (!expects_body(req.method)) {
    if (has_te || (has_cl && header(req, "Content-Length") != "0"))
      return ApiError("bad-request", req.method + " requests take no body");
    return std::nullopt;
  }
  if (has_te) {
    ApiError chunked = chunked_body_refusal();
    // The upload route refuses a chunked body after draining a bounded amount of it, so the
    // client, still sending, reads the answer instead of a reset connection.
    if (!before_body && req.method == "POST" && req.path == proto::captures_path() &&
        header(req, "Transfer-Encoding") == "chunked")
      return std::nullopt;
    return chunked;
  }
  std::string encoding = header(req, "Content-Encoding");
  if (!encoding.empty() && encoding != "identity")
    return ApiError("unsupported-content-encoding",
                    "Content-Encoding '" + printable(encoding) +
                        "' is not accepted; upload the photo as it is");
  if (!has_cl) {
    if (req.method == "DELETE") return std::nullopt;
    return ApiError("length-required", "a Content-Length header is required");
  }
  std::string cl = header(req, "Content-Length");
  if (cl.empty() || cl.size() > 19 || cl.find_first_not_of("0123456789") != std::string::npos)
    return ApiError("bad-request", "Content-Length is not a number");
  uint64_t length = std::stoull(cl);
  if (length > config.max_body_bytes) {
    ApiError too_large = too_large_refusal(cl, config.max_body_bytes);
    // Refused before the body: the client has not sent it yet, so nothing is wasted.
    if (before_body) return too_large;
    // Mid-stream, a client still sending would see its connection reset instead of our
    // answer. Up to kDrainLimit past the limit, cpp-httplib reads and discards the body and
    // answers 413 itself (error handler below); beyond that the connection is not worth it.
    constexpr uint64_t kDrainLimit = 16u << 20;
    if (length > config.max_body_bytes + kDrainLimit) return too_large;
  }
  return std::nullopt;
}

std::string Service::Impl::authenticate(const httplib::Request& req) {
  if (config.auth == AuthMode::kNone) return kAnonymousTenant;
  std::string value = header(req, "Authorization");
  auto challenge = [](ApiError e, bool invalid) {
    return e.header("WWW-Authenticate", invalid
                                            ? "Bearer realm=\"flashmat\", error=\"invalid_token\""
                                            : "Bearer realm=\"flashmat\"");
  };
  if (value.empty()) {
    // Fail closed: revoking the last key must not open the server to anonymous uploads.
    if (config.auth == AuthMode::kAuto && !store.any_key_created()) return kAnonymousTenant;
    throw challenge(ApiError("unauthorized",
                             "this server requires an API key: send 'Authorization: Bearer "
                             "<key>'"),
                    false);
  }
  std::string scheme = value.substr(0, 7);
  for (auto& c : scheme) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (scheme != "bearer ")
    throw challenge(ApiError("unauthorized", "the Authorization header must be 'Bearer <key>'"),
                    true);
  std::string token = value.substr(7);
  while (!token.empty() && token.front() == ' ') token.erase(token.begin());
  while (!token.empty() && token.back() == ' ') token.pop_back();
  auto tenant = store.tenant_for_token(sha256_hex(token));
  if (!tenant) throw challenge(ApiError("unauthorized", "the API key is not valid"), true);
  return *tenant;
}

void Service::Impl::log_request(const httplib::Request& req, const httplib::Response& res) {
  RequestContext& ctx = request_context();
  double seconds =
      ctx.active ? std::chrono::duration<double>(Clock::now() - ctx.start).count() : 0.0;
  metrics.observe_request(ctx.route, req.method, res.status, seconds);
  nlohmann::json line = {{"event", "request"},
                         {"request_id", ctx.request_id},
                         {"method", req.method},
                         {"path", printable(req.path)},
                         {"route", ctx.route},
                         {"status", res.status},
                         {"duration_ms", seconds * 1000.0},
                         {"bytes_in", ctx.bytes_in >= 0 ? uint64_t(ctx.bytes_in) : req.body.size()},
                         {"bytes_out", response_bytes(res)},
                         {"remote", req.remote_addr}};
  if (!ctx.tenant.empty()) line["tenant"] = ctx.tenant;
  if (!ctx.capture.empty()) line["capture"] = ctx.capture;
  log(line);
  ctx = RequestContext{};
}

}  // namespace flashmat::server
