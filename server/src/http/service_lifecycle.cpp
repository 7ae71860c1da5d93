// Service's public face: construction, binding (with the loopback rule), serving, stopping
// and draining.
#include <thread>

#include "http/service_impl.h"

namespace flashmat::server {
namespace {

bool is_loopback(const std::string& host) {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

}  // namespace

Service::Service(ServiceConfig config, std::unique_ptr<CaptureEngine> engine, LogSink log)
    : impl_(std::make_unique<Impl>(std::move(config), std::move(engine), std::move(log))) {}

Service::~Service() = default;

int Service::bind() {
  Impl& s = *impl_;
  bool keys_off = s.config.auth == AuthMode::kNone ||
                  (s.config.auth == AuthMode::kAuto && !s.store.any_key_created());
  if (!is_loopback(s.config.host) && keys_off && !s.config.force_insecure_bind)
    throw std::runtime_error(
        "refusing to listen on " + s.config.host +
        " without API keys: create one with 'flashmat-server keys create NAME', or pass "
        "--force-insecure-bind if a proxy in front authenticates");
  int port = s.config.port;
  if (port == 0) {
    port = s.http.bind_to_any_port(s.config.host);
    if (port < 0) throw std::runtime_error("cannot listen on " + s.config.host);
  } else if (!s.http.bind_to_port(s.config.host, port)) {
    throw std::runtime_error("cannot listen on " + s.config.host + ":" + std::to_string(port));
  }
  s.config.port = port;
  s.bound = true;
  s.log({{"event", "listening"},
         {"host", s.config.host},
         {"port", port},
         {"engine", s.engine->status().name},
         {"workers", s.config.workers},
         {"queue_capacity", s.config.queue_capacity}});
  return port;
}

bool Service::serve() {
  Impl& s = *impl_;
  if (!s.bound) throw std::logic_error("Service::serve before bind");
  s.workers.start(s.config.workers);
  s.serving.store(true);
  if (s.stopped.load()) return true;
  bool ok = s.http.listen_after_bind();
  s.serving.store(false);
  return ok;
}

void Service::stop() {
  Impl& s = *impl_;
  s.accepting.store(false);
  s.stopped.store(true);
  // serve() may be between its stopped check and the listener starting: wait for it.
  for (int i = 0; i < 2000 && s.serving.load() && !s.http.is_running(); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  s.http.stop();
}

void Service::drain() {
  Impl& s = *impl_;
  int running = s.workers.running();
  s.workers.drain(std::chrono::milliseconds(s.config.drain_timeout_ms));
  // What the next start will find: the store's queued captures, including those the drain
  // cancelled back to queued (the in-memory queue no longer holds them).
  int64_t queued = -1;
  try {
    queued = s.store.count_queued();
  } catch (const std::exception&) {
    // The store is unreachable: -1 says unknown.
  }
  s.log({{"event", "drained"}, {"were_running", running}, {"queued", queued}});
}

bool Service::wait_until_serving(int timeout_ms) {
  for (int i = 0; i < timeout_ms; ++i) {
    if (impl_->http.is_running()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return impl_->http.is_running();
}

std::vector<RouteSpec> Service::routes() const {
  std::vector<RouteSpec> out;
  for (const auto& r : impl_->routes) out.push_back(r.spec);
  return out;
}

Store& Service::store() { return impl_->store; }
const ServiceConfig& Service::config() const { return impl_->config; }

}  // namespace flashmat::server
