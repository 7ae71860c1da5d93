// Operational routes: liveness, readiness, Prometheus metrics and the API's own description.
// None needs an API key (the proxy keeps /metrics internal; see deploy/nginx/flashmat.conf).
#include "http/service_impl.h"

namespace flashmat::server {

proto::Readiness Service::Impl::readiness() {
  proto::Readiness r;
  EngineStatus status = engine->status();
  r.model_loaded = status.loaded;
  r.model_trained = status.trained;
  r.model = status.description;
  // The queue is in the store (shared with other processes on PostgreSQL): its depth is the
  // store's count, and a store that cannot answer is not writable.
  bool reachable = true;
  try {
    r.queue_depth = store.count_queued();
  } catch (const DbError&) {
    reachable = false;
    r.queue_depth = -1;
  }
  // A full disk still grants the write lock: a recent refused write is what tells.
  r.db_writable = reachable && store.writable() &&
                  now_ms() - storage_full_ms.load() > kStorageFullHoldMs;
  r.accepting = accepting.load();
  r.queue_capacity = static_cast<int64_t>(queue.capacity());
  r.running = workers.running();
  r.workers = config.workers;
  r.ready = r.model_loaded && r.db_writable && r.accepting && r.queue_depth < r.queue_capacity;
  return r;
}

void Service::Impl::register_health_routes() {
  route("GET", proto::health_path(), false,
        [](const httplib::Request&, httplib::Response& res, const PathParams&) {
          res.set_header("Cache-Control", "no-store");
          send_json(res, 200, {{"status", "ok"}});
        });

  route("GET", proto::readiness_path(), false,
        [this](const httplib::Request&, httplib::Response& res, const PathParams&) {
          proto::Readiness r = readiness();
          res.set_header("Cache-Control", "no-store");
          if (r.ready) return send_json(res, 200, r);
          // Not ready is an error response, so a problem, with the checks as an extension.
          std::string why = !r.model_loaded  ? "the model is not loaded"
                            : !r.db_writable ? "the database is not writable (or full)"
                            : !r.accepting   ? "the server is shutting down"
                                             : "the capture queue is full";
          nlohmann::json body = {{"type", proto::problem_type("not-ready")},
                                 {"title", problem_def("not-ready").title},
                                 {"status", 503},
                                 {"detail", why},
                                 {"instance", proto::readiness_path()},
                                 {"request_id", request_context().request_id},
                                 {"readiness", r}};
          res.status = 503;
          res.set_header("Retry-After", std::to_string(config.retry_after_s));
          res.set_content(dump_json(body), "application/problem+json");
        });

  route("GET", proto::metrics_path(), false,
        [this](const httplib::Request&, httplib::Response& res, const PathParams&) {
          std::vector<Gauge> gauges;
          auto by_state_counts = store.count_by_state();
          gauges.push_back({"flashmat_queue_depth",
                            "Captures queued, not yet started (in the whole store).",
                            {{"", double(by_state_counts[proto::CaptureState::kQueued])}}});
          gauges.push_back({"flashmat_queue_capacity",
                            "Queued captures before uploads get 503.",
                            {{"", double(queue.capacity())}}});
          gauges.push_back({"flashmat_jobs_running",
                            "Captures a worker is processing now.",
                            {{"", double(workers.running())}}});
          gauges.push_back(
              {"flashmat_workers", "Inference workers.", {{"", double(config.workers)}}});
          Gauge by_state{"flashmat_captures", "Stored captures by state.", {}};
          for (const auto& [state, n] : by_state_counts)
            by_state.samples.push_back(
                {std::string("state=\"") + proto::state_name(state) + "\"", double(n)});
          gauges.push_back(by_state);
          EngineStatus status = engine->status();
          gauges.push_back({"flashmat_model_trained",
                            "1 when the engine runs trained weights, 0 for an untrained network "
                            "or a fake engine.",
                            {{"engine=\"" + status.name + "\"", status.trained ? 1.0 : 0.0}}});
          res.set_header("Cache-Control", "no-store");
          res.status = 200;
          res.set_content(metrics.render(gauges), "text/plain; version=0.0.4; charset=utf-8");
        });

  route("GET", proto::openapi_path(), false,
        [](const httplib::Request&, httplib::Response& res, const PathParams&) {
          res.status = 200;
          res.set_content(proto::openapi_yaml(), "application/yaml");
        });
}

}  // namespace flashmat::server
