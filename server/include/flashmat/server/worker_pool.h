// Inference workers, apart from the HTTP threads: each takes a capture id from the JobQueue,
// marks it running, runs the engine and stores the outputs (or the failure) in one transaction.
// A capture deleted meanwhile is skipped; one whose engine is cancelled by a drain goes back to
// queued, so a restart finishes it. Store failures are retried with backoff, never dropped.
//
// Thread safety: start/drain from one controlling thread; running() from anywhere.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "flashmat/server/capture_store.h"
#include "flashmat/server/engine.h"
#include "flashmat/server/job_queue.h"
#include "flashmat/server/metrics.h"

namespace flashmat::server {

// One JSON object per line; the service's structured log.
using LogSink = std::function<void(const nlohmann::json& event)>;

class WorkerPool {
 public:
  WorkerPool(CaptureStore& store, JobQueue& queue, const CaptureEngine& engine, Metrics& metrics,
             LogSink log);
  ~WorkerPool();  // drains without waiting if still running

  void start(int workers);
  // Stops taking new work; waits up to `grace` for running captures to finish, then cancels
  // the rest (the engine stops at its next stage boundary and they go back to queued) and
  // joins. Queued captures stay queued in the database.
  void drain(std::chrono::milliseconds grace);
  int running() const { return running_.load(); }
  int workers() const { return static_cast<int>(threads_.size()); }

 private:
  static constexpr int kMaxStoreBackoffMs = 2000;

  void loop();
  void process(const std::string& id);
  // Runs a store call, retrying DbError (busy, disk full) with backoff until a drain.
  template <typename F>
  auto with_store_retries(const std::string& id, const char* what, F&& call);

  CaptureStore& store_;
  JobQueue& queue_;
  const CaptureEngine& engine_;
  Metrics& metrics_;
  LogSink log_;
  std::vector<std::thread> threads_;
  std::atomic<int> running_{0};
  std::atomic<bool> cancel_{false};
};

}  // namespace flashmat::server
