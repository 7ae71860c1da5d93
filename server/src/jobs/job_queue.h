// Admission and wake-ups for the job queue. The queue itself lives in the store (store.h), so
// that several processes can share it; this class bounds what one process admits and wakes
// its workers when it has stored new work. Capacity applies to new uploads only: a producer
// first reserves a slot against the store's queued count (the upload is refused with 503 when
// none is free), then stores the capture durably, then commits the reservation, which wakes a
// worker. Work already in the store is never refused or dropped.
//
// Thread safety: all methods are safe for concurrent use; one mutex guards everything.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <mutex>

namespace flashmat::server {

class JobQueue {
 public:
  explicit JobQueue(size_t capacity) : capacity_(capacity) {}

  // False when `queued` (the store's count) plus the reservations not yet committed reach
  // the capacity, or when closed.
  bool try_reserve(int64_t queued);
  void cancel_reservation();
  void commit_reservation();  // the capture is stored: wakes one worker

  void notify();  // wakes one worker (or the next to wait)
  // Until notified, closed or `timeout`; false once closed.
  bool wait(std::chrono::milliseconds timeout);
  void close();
  bool closed() const;

  size_t capacity() const { return capacity_; }

 private:
  static constexpr size_t kMaxWakeups = 64;
  const size_t capacity_;
  mutable std::mutex mutex_;
  std::condition_variable ready_;
  size_t reserved_ = 0;
  size_t wakeups_ = 0;  // notifications no worker has taken yet
  bool closed_ = false;
};

}  // namespace flashmat::server
