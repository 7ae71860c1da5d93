#include "jobs/worker_pool.h"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>

#include "crypto.h"
#include "flashmat/base/error.h"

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

std::string worker_identity() {
  char host[256] = {};
  if (gethostname(host, sizeof host - 1) != 0) host[0] = '\0';
  std::string suffix;
  for (uint8_t b : random_bytes(3)) {
    static const char* hex = "0123456789abcdef";
    suffix += hex[b >> 4];
    suffix += hex[b & 15];
  }
  return std::string(host[0] ? host : "host") + ":" + std::to_string(getpid()) + ":" + suffix;
}

WorkerPool::WorkerPool(Store& store, JobQueue& queue, const CaptureEngine& engine,
                       Metrics& metrics, LogSink log, WorkerOptions options)
    : store_(store),
      queue_(queue),
      engine_(engine),
      metrics_(metrics),
      log_(std::move(log)),
      options_(options),
      identity_(worker_identity()) {}

WorkerPool::~WorkerPool() {
  if (!threads_.empty()) drain(std::chrono::milliseconds(0));
}

void WorkerPool::start(int workers) {
  for (int i = 0; i < workers; ++i) {
    std::string worker = identity_ + "/" + std::to_string(i);
    threads_.emplace_back([this, worker] { loop(worker); });
  }
  if (workers > 0) renewer_ = std::thread([this] { renew_leases(); });
}

void WorkerPool::drain(std::chrono::milliseconds grace) {
  queue_.close();
  auto deadline = Clock::now() + grace;
  while (running_.load() > 0 && Clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  cancel_.store(true);
  for (auto& t : threads_) t.join();
  threads_.clear();
  if (renewer_.joinable()) renewer_.join();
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

void WorkerPool::loop(const std::string& worker) {
  // Inference threads yield the CPU to the HTTP threads (Linux nice is per thread): accepting
  // an upload or serving a GET must not wait behind a forward pass on a busy machine.
  setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)), 10);
  auto backoff = std::chrono::milliseconds(50);
  while (!queue_.closed()) {
    std::optional<CaptureRecord> job;
    try {
      job = store_.claim(worker, options_.lease_ms, options_.max_attempts);
      backoff = std::chrono::milliseconds(50);
    } catch (const DbError& e) {
      // Logged as a retry: the store being away must not end the worker.
      log_({{"event", "store_retry"},
            {"capture", ""},
            {"operation", "claim"},
            {"retry_in_ms", backoff.count()},
            {"error", e.what()}});
      queue_.wait(backoff);
      backoff = std::min(backoff * 2, std::chrono::milliseconds(kMaxStoreBackoffMs));
      continue;
    }
    if (!job) {
      queue_.wait(std::chrono::milliseconds(options_.poll_ms));
      continue;
    }
    running_.fetch_add(1);
    {
      std::lock_guard<std::mutex> lock(held_mutex_);
      held_[job->id] = worker;
    }
    try {
      if (queue_.closed())  // claimed as the drain began: hand it back
        with_store_retries(job->id, "requeue", [&] { return store_.requeue(job->id, worker); });
      else
        process(*job, worker);
    } catch (const std::exception& e) {
      // Only a drain ends store retries early: the capture stays running in the store, and
      // its lease lapses so that the next claim (here or in another process) runs it.
      log_({{"event", "worker_error"}, {"capture", job->id}, {"error", e.what()}});
    }
    {
      std::lock_guard<std::mutex> lock(held_mutex_);
      held_.erase(job->id);
    }
    running_.fetch_sub(1);
  }
}

void WorkerPool::renew_leases() {
  // A third of the lease between renewals: two renewals can fail (a busy or restarting
  // database) before another worker may take the capture.
  const auto period = std::chrono::milliseconds(std::max<int64_t>(10, options_.lease_ms / 3));
  while (!cancel_.load() || running_.load() > 0) {
    for (auto until = Clock::now() + period; Clock::now() < until;) {
      if (cancel_.load() && running_.load() == 0) return;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    std::map<std::string, std::string> held;
    {
      std::lock_guard<std::mutex> lock(held_mutex_);
      held = held_;
    }
    for (const auto& [id, worker] : held) {
      try {
        if (!store_.renew(id, worker, options_.lease_ms))
          log_({{"event", "lease_lost"}, {"capture", id}, {"worker", worker}});
      } catch (const DbError& e) {
        log_({{"event", "lease_renewal_failed"}, {"capture", id}, {"error", e.what()}});
      }
    }
  }
}

void WorkerPool::take_large_slot(const CaptureRecord& record) {
  std::unique_lock<std::mutex> lock(large_mutex_);
  const int slots = std::max(1, options_.max_large_captures);
  if (large_running_ >= slots)
    log_({{"event", "large_capture_waiting"}, {"capture", record.id},
          {"resolution", record.params.resolution}, {"running", large_running_}});
  while (large_running_ >= slots && !cancel_.load())
    large_done_.wait_for(lock, std::chrono::milliseconds(100));
  if (cancel_.load()) throw Cancelled();
  ++large_running_;
}

void WorkerPool::release_large_slot() {
  {
    std::lock_guard<std::mutex> lock(large_mutex_);
    --large_running_;
  }
  large_done_.notify_one();
}

void WorkerPool::process(const CaptureRecord& record, const std::string& worker) {
  const std::string& id = record.id;
  auto photo = with_store_retries(id, "read", [&] { return store_.photo(id); });
  if (!photo) return;  // deleted since the claim

  auto started = Clock::now();
  proto::StageTimings timings;
  if (record.started_ms) timings["queued"] = double(*record.started_ms - record.created_ms);
  auto finish_timings = [&](proto::StageTimings t) {
    for (const auto& [k, v] : timings) t[k] = v;
    t["total"] = std::chrono::duration<double, std::milli>(Clock::now() - started).count();
    return t;
  };

  try {
    // A large capture waits for a slot (renewing its lease meanwhile, as it is held).
    const bool large = record.params.resolution >= kLargeResolution;
    if (large) take_large_slot(record);
    struct SlotGuard {
      WorkerPool* pool;
      ~SlotGuard() {
        if (pool) pool->release_large_slot();
      }
    } slot{large ? this : nullptr};
    EngineResult result = engine_.run(*photo, record.params, cancel_);
    EngineStatus status = engine_.status();
    auto t = finish_timings(result.timings);
    auto store_start = Clock::now();
    bool stored = with_store_retries(id, "complete", [&] {
      return store_.complete(id, worker, result.outputs, t, status.description, status.trained,
                             result.refinement);
    });
    // The write cannot record its own duration; metrics and the log get it.
    double store_ms = std::chrono::duration<double, std::milli>(Clock::now() - store_start).count();
    if (stored) {
      metrics_.count_job("done");
      for (const auto& [stage, ms] : t) metrics_.observe_stage(stage, ms / 1000.0);
      metrics_.observe_stage("store", store_ms / 1000.0);
      log_({{"event", "capture_done"}, {"capture", id}, {"timings_ms", t}, {"store_ms", store_ms}});
    } else {
      // Deleted meanwhile, or the lease lapsed and another worker has the capture now.
      log_({{"event", "capture_result_dropped"}, {"capture", id}, {"worker", worker}});
    }
  } catch (const Cancelled&) {
    with_store_retries(id, "requeue", [&] { return store_.requeue(id, worker); });
    metrics_.count_job("requeued");
    log_({{"event", "capture_requeued"}, {"capture", id}, {"reason", "drain"}});
  } catch (const Error& e) {
    std::string slug = slug_for(e.code());
    // Weights and I/O errors are the server's, and their text names server files.
    std::string detail = slug == "processing-failed" ? "processing the capture failed on the server"
                                                     : std::string(e.what());
    with_store_retries(id, "fail",
                       [&] { return store_.fail(id, worker, slug, detail, finish_timings({})); });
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
      return store_.fail(id, worker, "processing-failed", "processing the capture failed on the server",
                         finish_timings({}));
    });
    metrics_.count_job("failed");
    log_({{"event", "capture_failed"}, {"capture", id}, {"error", e.what()}});
  }
}

}  // namespace flashmat::server
