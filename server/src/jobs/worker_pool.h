// Inference workers, apart from the HTTP threads: each claims the oldest queued capture from
// the store under a lease (store.h), runs the engine and stores the outputs (or the failure)
// in one transaction. A renewer thread extends the leases of running captures, so a capture
// only goes to another worker (in this process or another) when its worker died. A worker
// waits for a wake-up from the JobQueue (an upload in this process) or polls the store every
// poll_ms (uploads through other processes, lapsed leases). A capture deleted meanwhile is
// skipped; one whose engine is cancelled by a drain goes back to queued. Store failures are
// retried with backoff, never dropped. Large captures (kLargeResolution and up) run at most
// max_large_captures at once, which bounds the process's memory.
//
// Thread safety: start/drain from one controlling thread; running() from anywhere.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "flashmat/server/engine.h"
#include "flashmat/server/log.h"
#include "jobs/job_queue.h"
#include "metrics.h"
#include "store/store.h"

namespace flashmat::server {

struct WorkerOptions {
  int64_t lease_ms = 30000;  // a dead worker's capture is taken again this long after
  int poll_ms = 500;         // how often an idle worker looks at the store without a wake-up
  int max_attempts = 3;      // starts before a capture that keeps killing workers fails
  // Captures with maps of at least kLargeResolution px run at most this many at once in this
  // process (each holds hundreds of MB at 1024 px and more at 2048); a worker that claims one
  // while the slots are taken waits for a slot.
  int max_large_captures = 1;
};
constexpr int kLargeResolution = 1024;

// Names this process's workers uniquely across machines: host, pid and a random suffix.
std::string worker_identity();

class WorkerPool {
 public:
  WorkerPool(Store& store, JobQueue& queue, const CaptureEngine& engine, Metrics& metrics,
             LogSink log, WorkerOptions options = {});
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

  void loop(const std::string& worker);
  void renew_leases();
  void process(const CaptureRecord& record, const std::string& worker);
  // A capture of kLargeResolution and more waits here for one of the max_large_captures slots
  // (throws Cancelled when the pool drains meanwhile); release_large_slot gives it back.
  void take_large_slot(const CaptureRecord& record);
  void release_large_slot();
  // Runs a store call, retrying DbError (busy, disk full) with backoff until a drain.
  template <typename F>
  auto with_store_retries(const std::string& id, const char* what, F&& call);

  Store& store_;
  JobQueue& queue_;
  const CaptureEngine& engine_;
  Metrics& metrics_;
  LogSink log_;
  WorkerOptions options_;
  std::string identity_;
  std::vector<std::thread> threads_;
  std::thread renewer_;
  std::mutex held_mutex_;  // guards held_
  std::map<std::string, std::string> held_;  // capture id -> worker, while it runs
  std::atomic<int> running_{0};
  std::atomic<bool> cancel_{false};
  std::mutex large_mutex_;  // guards large_running_
  std::condition_variable large_done_;
  int large_running_ = 0;
};

}  // namespace flashmat::server
