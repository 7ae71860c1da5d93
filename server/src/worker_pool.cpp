#include "flashmat/server/worker_pool.h"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>

#include "flashmat/error.h"

namespace flashmat::server {
namespace {

using Clock = std::chrono::steady_clock;

// Problem slug for an engine error; matches the HTTP layer's mapping (problem.cpp).
std::string slug_for(ErrorCode code) {
  switch (code) {
    case ErrorCode::kIoError:
    case ErrorCode::kBadWeights:
      return "processing-failed";
    default:
      return error_code_name(code);
  }
}

}  // namespace

WorkerPool::WorkerPool(CaptureStore& store, JobQueue& queue, const CaptureEngine& engine,
                       Metrics& metrics, LogSink log)
    : store_(store), queue_(queue), engine_(engine), metrics_(metrics), log_(std::move(log)) {}

WorkerPool::~WorkerPool() {
  if (!threads_.empty()) drain(std::chrono::milliseconds(0));
}

void WorkerPool::start(int workers) {
  for (int i = 0; i < workers; ++i) threads_.emplace_back([this] { loop(); });
}

void WorkerPool::drain(std::chrono::milliseconds grace) {
  queue_.close();
  auto deadline = Clock::now() + grace;
  while (running_.load() > 0 && Clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  cancel_.store(true);
  for (auto& t : threads_) t.join();
  threads_.clear();
}

void WorkerPool::loop() {
  // Inference threads yield the CPU to the HTTP threads (Linux nice is per thread): accepting
  // an upload or serving a GET must not wait behind a forward pass on a busy machine.
  setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10);
  while (auto id = queue_.pop()) {
    running_.fetch_add(1);
    try {
      process(*id);
    } catch (const std::exception& e) {
      // Only a drain ends store retries early: the capture stays queued or running in the
      // database, and the next start's recovery runs it.
      log_({{"event", "worker_error"}, {"capture", *id}, {"error", e.what()}});
    }
    running_.fetch_sub(1);
  }
}

template <typename F>
auto WorkerPool::with_store_retries(const std::string& id, const char* what, F&& call) {
  // A busy or full database is usually transient; dropping the call would strand an accepted
  // capture until a restart, so retry with a capped backoff until it works or a drain cancels.
  auto backoff = std::chrono::milliseconds(50);
  for (int attempt = 1;; ++attempt) {
    try {
      return call();
    } catch (const DbError& e) {
      log_({{"event", "store_retry"},
            {"capture", id},
            {"operation", what},
            {"attempt", attempt},
            {"retry_in_ms", backoff.count()},
            {"error", e.what()}});
      if (cancel_.load()) throw;
    }
    for (auto until = Clock::now() + backoff; Clock::now() < until && !cancel_.load();)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (cancel_.load()) throw DbError(std::string(what) + " still failing at drain");
    backoff = std::min(backoff * 2, std::chrono::milliseconds(kMaxStoreBackoffMs));
  }
}

void WorkerPool::process(const std::string& id) {
  bool claimed = with_store_retries(id, "mark_running", [&] { return store_.mark_running(id); });
  if (!claimed) return;  // deleted (or already handled) meanwhile
  auto record = with_store_retries(id, "read", [&] { return store_.find_any_tenant(id); });
  auto photo = with_store_retries(id, "read", [&] { return store_.photo(id); });
  if (!record || !photo) return;  // deleted between the two statements

  auto started = Clock::now();
  proto::StageTimings timings;
  if (record->started_ms) timings["queued"] = double(*record->started_ms - record->created_ms);
  auto finish_timings = [&](proto::StageTimings t) {
    for (const auto& [k, v] : timings) t[k] = v;
    t["total"] = std::chrono::duration<double, std::milli>(Clock::now() - started).count();
    return t;
  };

  try {
    EngineResult result = engine_.run(*photo, record->params, cancel_);
    EngineStatus status = engine_.status();
    auto t = finish_timings(result.timings);
    auto store_start = Clock::now();
    bool stored = with_store_retries(id, "complete", [&] {
      return store_.complete(id, result.outputs, t, status.description, status.trained);
    });
    // The write cannot record its own duration; metrics and the log get it.
    double store_ms = std::chrono::duration<double, std::milli>(Clock::now() - store_start).count();
    if (stored) {
      metrics_.count_job("done");
      for (const auto& [stage, ms] : t) metrics_.observe_stage(stage, ms / 1000.0);
      metrics_.observe_stage("store", store_ms / 1000.0);
      log_({{"event", "capture_done"}, {"capture", id}, {"timings_ms", t}, {"store_ms", store_ms}});
    }
  } catch (const Cancelled&) {
    with_store_retries(id, "requeue", [&] { return store_.requeue(id); });
    metrics_.count_job("requeued");
    log_({{"event", "capture_requeued"}, {"capture", id}, {"reason", "drain"}});
  } catch (const Error& e) {
    std::string slug = slug_for(e.code());
    // Weights and I/O errors are the server's, and their text names server files.
    std::string detail = slug == "processing-failed" ? "processing the capture failed on the server"
                                                     : std::string(e.what());
    with_store_retries(id, "fail",
                       [&] { return store_.fail(id, slug, detail, finish_timings({})); });
    metrics_.count_job("failed");
    log_({{"event", "capture_failed"},
          {"capture", id},
          {"code", error_code_name(e.code())},
          {"error", e.what()}});
  } catch (const DbError&) {
    throw;
  } catch (const std::exception& e) {
    // Internal: the log gets the text, the client a generic detail.
    with_store_retries(id, "fail", [&] {
      return store_.fail(id, "processing-failed", "processing the capture failed on the server",
                         finish_timings({}));
    });
    metrics_.count_job("failed");
    log_({{"event", "capture_failed"}, {"capture", id}, {"error", e.what()}});
  }
}

}  // namespace flashmat::server
